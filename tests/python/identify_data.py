"""Synthetic rig measurements for the acceptance tests of `ipc identify` (test_identify.py).

The data come from the shipped FMUs themselves, run through fmpy: IPC_Plant.fmu with one
catalogue effect switched on through its start values, and, for closed-loop experiments,
IPC_Controller.fmu (SMC) closing the loop. The plant's own sensor model adds white noise and
encoder quantisation to x_meas / theta_meas, and the CSV is written from those measured
signals plus the force *commanded* to the plant, so the identification sees what a rig
would log and nothing else (no true states, no velocities, no F_drive).

Two experiments:

* ``closed_loop``: the pendulum balanced upright by the SMC, with an excitation (a random-
  phase multisine; a PRBS is also available) added to the controller's force, while the
  cart's set point sweeps slowly along the rail. Columns time, theta, x, F (F = controller
  force + excitation, the total command).
* ``free_swing``: the cart clamped (cart_fixed), the pendulum released from a hanging
  position and left to swing. Columns time, theta.

Everything is deterministic given the arguments (the noise is the plant's seeded noise,
the excitation's phases come from a numpy Generator seeded by the caller).
"""

from __future__ import annotations

import csv
import math
import os
import pathlib
import shutil
import tempfile
from dataclasses import dataclass

import numpy as np

import fmpy
from fmpy.fmi2 import FMU2Slave

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
FMU_DIR = pathlib.Path(os.environ.get("IPC_FMU_DIR", REPO_ROOT / "target" / "fmu"))
PLANT_FMU = FMU_DIR / "IPC_Plant.fmu"
CONTROLLER_FMU = FMU_DIR / "IPC_Controller.fmu"

#: Communication step of every experiment (the rig's 1 kHz logging rate) [s].
H = 1e-3

#: The rig's sensors, as plant-FMU parameters: white noise and encoder quantisation
#: (theta: a 4096-count encoder).
SENSORS = {
    "x_noise_std": 2e-4,
    "theta_noise_std": 5e-4,
    "x_resolution": 1e-4,
    "theta_resolution": 2.0 * math.pi / 4096,
}


@dataclass
class _Unit:
    """One extracted FMU: its model description and variables by name."""

    path: pathlib.Path
    unzipdir: str
    md: object
    variables: dict

    @classmethod
    def load(cls, path: pathlib.Path, unzipdir: str) -> "_Unit":
        if not path.is_file():
            raise FileNotFoundError(
                f"{path} is missing: build it with `cargo run --release -p ipc-cli -- bundle`")
        fmpy.extract(str(path), unzipdir)
        md = fmpy.read_model_description(unzipdir, validate=False)
        return cls(path, unzipdir, md, {v.name: v for v in md.modelVariables})

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def instance(self, name: str) -> FMU2Slave:
        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate(loggingOn=False)
        return s

    def set_start(self, slave: FMU2Slave, values: dict):
        """Set start values by name, typed after the model description."""
        for name, value in values.items():
            v = self.variables.get(name)
            if v is None:
                raise KeyError(f"{self.path.name} has no variable {name!r}")
            if v.type == "Real":
                slave.setReal([v.valueReference], [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                slave.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                slave.setBoolean([v.valueReference], [bool(value)])
            else:
                slave.setString([v.valueReference], [str(value)])


class Rig:
    """The plant and controller FMUs extracted once; experiments as methods."""

    def __init__(self, workdir: str | None = None):
        self._own = workdir is None
        self.workdir = workdir or tempfile.mkdtemp(prefix="ipc_identify_rig_")
        self.plant = _Unit.load(PLANT_FMU, os.path.join(self.workdir, "plant"))
        self.controller = _Unit.load(CONTROLLER_FMU, os.path.join(self.workdir, "controller"))
        self._count = 0

    def close(self):
        if self._own:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def _name(self, what):
        self._count += 1
        return f"{what}{self._count}"

    def _start(self, unit: _Unit, values: dict, stop: float) -> FMU2Slave:
        s = unit.instance(self._name(unit.path.stem))
        s.setupExperiment(startTime=0.0, stopTime=stop)
        unit.set_start(s, values)
        s.enterInitializationMode()
        s.exitInitializationMode()
        return s

    # ------------------------------------------------------------------ experiments

    def closed_loop(self, effect: dict, duration: float, excitation, reference=None, theta0=0.03,
                    x0=0.0, noise_seed=1, controller: dict | None = None) -> dict:
        """Upright pendulum balanced by the SMC, `excitation(t)` [N] added to its force.

        Each step k: sensors (x_meas, theta_meas and the true velocities, as the closed loop
        of the project wires them) -> controller -> F_k = F_ctl + excitation(t_k) -> plant,
        then both FMUs step over [t_k, t_k + H]. Row k holds t_k, the sensors at t_k and F_k.
        `reference(t) -> (r, r_dot)` moves the cart's set point: the controller is given
        x_meas - r and x_dot - r_dot (the SMC regulates its output to zero, so the cart
        follows r), which makes the cart travel along the rail.
        """
        n = int(round(duration / H))
        plant_start = {**SENSORS, "noise_seed": noise_seed, "theta0": theta0, "x0": x0, **effect}
        ctl_start = {"algorithm": 1, **(controller or {})}
        P = self._start(self.plant, plant_start, duration)
        C = self._start(self.controller, ctl_start, duration)
        try:
            sensed = [self.plant.vr(n) for n in ("x_meas", "x_dot", "theta_meas", "theta_dot")]
            ctl_in = [self.controller.vr(n) for n in ("x", "x_dot", "theta", "theta_dot")]
            ctl_f, ctl_status = [self.controller.vr("F")], [self.controller.vr("status")]
            plant_f = [self.plant.vr("F")]
            truth = [self.plant.vr(n) for n in ("x", "theta", "x_dot", "theta_dot")]
            t = np.arange(n + 1) * H
            rows = np.empty((n + 1, 7))
            worst_status = 0
            for k in range(n + 1):
                s = P.getReal(sensed)
                if reference is None:
                    C.setReal(ctl_in, s)
                else:
                    r, r_dot = reference(t[k])
                    C.setReal(ctl_in, [s[0] - r, s[1] - r_dot, s[2], s[3]])
                f = C.getReal(ctl_f)[0] + excitation(t[k])
                worst_status = max(worst_status, C.getInteger(ctl_status)[0])
                P.setReal(plant_f, [f])
                rows[k, :3] = (s[2], s[0], f)
                rows[k, 3:] = P.getReal(truth)
                if k == n:
                    break
                P.doStep(t[k], H)
                C.doStep(t[k], H)
        finally:
            for s in (P, C):
                s.terminate()
                s.freeInstance()
        # Underscored entries are the truth, for checks of the experiment; never written.
        return {"time": t, "theta": rows[:, 0], "x": rows[:, 1], "F": rows[:, 2],
                "_x_true": rows[:, 3], "_theta_true": rows[:, 4], "_x_dot_true": rows[:, 5],
                "_theta_dot_true": rows[:, 6], "_status": worst_status}

    def free_swing(self, effect: dict, duration: float, theta0=math.pi - 0.6, theta_dot0=0.0,
                   noise_seed=1) -> dict:
        """Pendulum on the clamped cart, released at `theta0` (pi = hanging down); no force."""
        n = int(round(duration / H))
        start = {**SENSORS, "noise_seed": noise_seed, "cart_fixed": True, "theta0": theta0,
                 "theta_dot0": theta_dot0, **effect}
        P = self._start(self.plant, start, duration)
        try:
            meas, true = [self.plant.vr("theta_meas")], [self.plant.vr("theta"), self.plant.vr("theta_dot")]
            t = np.arange(n + 1) * H
            theta = np.empty(n + 1)
            theta_true = np.empty((n + 1, 2))
            for k in range(n + 1):
                theta[k] = P.getReal(meas)[0]
                theta_true[k] = P.getReal(true)
                if k == n:
                    break
                P.doStep(t[k], H)
        finally:
            P.terminate()
            P.freeInstance()
        return {"time": t, "theta": theta, "_theta_true": theta_true[:, 0], "_theta_dot_true": theta_true[:, 1]}


# ---------------------------------------------------------------------- excitations

def multisine(rms: float, f_lo: float, f_hi: float, n_lines: int, seed: int):
    """Random-phase multisine with `n_lines` log-spaced lines in [f_lo, f_hi] Hz and the
    given RMS [N]; returns excitation(t)."""
    rng = np.random.default_rng(seed)
    freqs = np.geomspace(f_lo, f_hi, n_lines)
    phases = rng.uniform(0.0, 2.0 * math.pi, n_lines)
    amp = rms * math.sqrt(2.0 / n_lines)
    w = 2.0 * math.pi * freqs

    def excitation(t):
        return float(amp * np.sum(np.sin(w * t + phases)))

    return excitation


def prbs(amplitude: float, dwell: float, seed: int, duration: float = 600.0):
    """Pseudo-random binary sequence +/-amplitude [N], switching (or not) every `dwell` s."""
    rng = np.random.default_rng(seed)
    levels = amplitude * np.where(rng.random(int(duration / dwell) + 2) < 0.5, -1.0, 1.0)

    def excitation(t):
        return float(levels[int(t / dwell)])

    return excitation


def sweep(amplitudes, periods):
    """Cart set point: a sum of slow sines, sum_i a_i sin(2 pi t / T_i) [m]; returns
    reference(t) -> (r, r_dot)."""
    a = np.asarray(amplitudes, dtype=float)
    w = 2.0 * math.pi / np.asarray(periods, dtype=float)

    def reference(t):
        return float(np.sum(a * np.sin(w * t))), float(np.sum(a * w * np.cos(w * t)))

    return reference


def combined(*parts):
    return lambda t: sum(p(t) for p in parts)


# ---------------------------------------------------------------------- CSV

def write_csv(path, record: dict, columns=("time", "theta", "x", "F")) -> pathlib.Path:
    """Write the logged columns of `record` (the measured ones only) with a header."""
    path = pathlib.Path(path)
    cols = [c for c in columns if c in record]
    data = np.column_stack([np.asarray(record[c], dtype=float) for c in cols])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for row in data:
            w.writerow([repr(float(v)) for v in row])
    return path


# ---------------------------------------------------------------------- the two experiments

#: Closed loop, upright: 30 s; the SMC balances the pendulum while its cart set point sweeps
#: +/-0.3 m along the rail (two slow sines) and a random-phase multisine of 10 N RMS
#: (16 lines, 0.3-5 Hz; peaks ~25 N) is added to the controller's force. The cart travels
#: over several periods of the paper's friction curve (2 pi / 32.34 = 0.19 m) at up to
#: ~0.5 m/s, and the pendulum leans by several degrees, so the force, mass, drive and rail
#: terms of the cart equation are all excited.
CLOSED_LOOP = dict(duration=30.0, theta0=0.03, excitation_rms=10.0, excitation_band=(0.3, 5.0),
                   excitation_lines=16, excitation_seed=3, sweep_amplitudes=(0.2, 0.1),
                   sweep_periods=(11.0, 4.3))

#: Free swing, hanging: 30 s, the cart clamped, the pendulum released at rest 1 rad (57 deg)
#: from the bottom.
FREE_SWING = dict(duration=30.0, amplitude=1.0)


def record(rig: Rig, experiment: str, effect: dict, noise_seed: int) -> dict:
    """Run one of the two standard experiments ("closed_loop" / "free_swing") with the plant
    start values `effect` on top of the rig's sensors."""
    if experiment == "closed_loop":
        d = CLOSED_LOOP
        exc = multisine(d["excitation_rms"], *d["excitation_band"], d["excitation_lines"],
                        seed=d["excitation_seed"])
        ref = sweep(d["sweep_amplitudes"], d["sweep_periods"])
        return rig.closed_loop(effect, d["duration"], exc, reference=ref, theta0=d["theta0"],
                               noise_seed=noise_seed)
    if experiment == "free_swing":
        d = FREE_SWING
        return rig.free_swing(effect, d["duration"], theta0=math.pi - d["amplitude"], noise_seed=noise_seed)
    raise ValueError(f"unknown experiment {experiment!r}")
