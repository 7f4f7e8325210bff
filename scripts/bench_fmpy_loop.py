"""Wall time of the 10 s, 1 kHz closed loop (nominal case) with fmpy as the master, hand-wired
exactly as ipc-sim's native master does it, for comparison with `cargo bench -p ipc-sim`."""
import sys
import time

import numpy as np
import fmpy
from fmpy.fmi2 import FMU2Slave


def slave(path, name):
    md = fmpy.read_model_description(path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    return s, {v.name: v.valueReference for v in md.modelVariables}


def run(fmu_dir, algorithm):
    p, pv = slave(f"{fmu_dir}/IPC_Plant.fmu", "plant")
    c, cv = slave(f"{fmu_dir}/IPC_Controller.fmu", "controller")
    start = time.perf_counter()
    for s in (p, c):
        s.instantiate()
        s.setupExperiment(startTime=0.0, stopTime=10.0)
    p.setReal([pv["x0"], pv["theta0"]], [0.7, np.deg2rad(8.0)])
    c.setInteger([cv["algorithm"]], [algorithm])
    for s in (p, c):
        s.enterInitializationMode()
    for s in (p, c):
        s.exitInitializationMode()
    outs = [pv[n] for n in ("x_meas", "x_dot", "theta_meas", "theta_dot")]
    ins = [cv[n] for n in ("x", "x_dot", "theta", "theta_dot")]
    f_out, f_in, h = [cv["F"]], [pv["F"]], 1e-3
    for k in range(10000):
        c.setReal(ins, p.getReal(outs))
        p.setReal(f_in, c.getReal(f_out))
        p.doStep(k * h, h)
        c.doStep(k * h, h)
    elapsed = time.perf_counter() - start
    for s in (p, c):
        s.terminate()
        s.freeInstance()
    return elapsed


if __name__ == "__main__":
    d = sys.argv[1] if len(sys.argv) > 1 else "target/fmu"
    for name, alg in (("SMC", 1), ("AFSMC", 2)):
        times = [run(d, alg) for _ in range(5)]
        print(f"fmpy closed loop, nominal, {name}: best {min(times) * 1e3:.1f} ms, median {sorted(times)[2] * 1e3:.1f} ms")
