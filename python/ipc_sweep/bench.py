"""Benchmark: closed-loop runs per second per core for the 10 s, 1 kHz scenario, in one process
and on the local Dask cluster.

    .venv/bin/python -m ipc_sweep bench [--spec mix|lengths] [--runs 2000] [--workers 1,2] [--repeat 1]

SPECs: ``mix`` (specs/bench_mix.toml, issue 14: pendulum lengths 0.25-0.5 m x cart masses
1.2-3.6 kg, SMC and AFSMC) and ``lengths`` (specs/bench.toml: lengths 0.30-0.45 m).

1. native: ``ipc sweep-batch`` alone on one core (the FMUs loaded once, every run instantiated,
   initialised and stepped 10 000 times through the FMI C API, metrics computed);
2. ``ipc sweep SPEC --in-process``: the driver, batches through ``ipc sweep-batch`` one after the
   other, results streamed to CSV;
3. ``ipc sweep SPEC --workers N``: the Dask local cluster, N single-threaded workers.

Each line gives the wall-clock rate (runs / (first submission .. last result); the cluster start
is reported apart) and the rate per CPU second (runs / the CPU time that every process of the
measurement used in that window: driver, scheduler, workers, ipc). On a machine shared with other work the wall rate
falls with the load while the CPU rate stays: both are printed, with the load average.
"""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SPECS = {"mix": "bench_mix.toml", "lengths": "bench.toml"}


def _default_ipc() -> str:
    env = os.environ.get("IPC_BIN")
    if env:
        return env
    checkout = os.path.join(os.path.dirname(os.path.dirname(HERE)), "target", "release", "ipc")
    if os.path.exists(checkout):
        return checkout
    found = shutil.which("ipc")
    if not found:
        raise SystemExit("bench: no ipc binary: give --ipc PATH (or $IPC_BIN)")
    return found


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _limited_spec(name: str, runs: int, directory: str) -> str:
    """The bench SPEC cut to about ``runs`` runs (fewer points on its first axis)."""
    text = open(os.path.join(HERE, "specs", SPECS[name])).read()
    m = re.search(r"points = (\d+)", text)
    others = 2  # controllers
    for n in re.findall(r"points = (\d+)", text)[1:]:
        others *= int(n)
    points = max(2, runs // others)
    text = text[: m.start()] + f"points = {points}" + text[m.end():]
    path = os.path.join(directory, "spec.toml")
    with open(path, "w") as f:
        f.write(text)
    return path


def _line(what: str, runs: int, wall: float, cpu: float, cores: int, extra: str = "") -> str:
    rate = runs / wall if wall > 0 else float("nan")
    return (f"{what}: {runs} runs in {wall:.2f} s = {rate:.1f} runs/s, {rate / cores:.1f} runs/s per core; "
            f"{runs / cpu:.1f} runs per CPU second{extra}")


def main(a) -> int:
    ipc = a.ipc or _default_ipc()
    scratch = a.out or tempfile.mkdtemp(prefix="ipc-sweep-bench-")
    os.makedirs(scratch, exist_ok=True)
    counts = [int(x) for x in a.workers.split(",") if x]
    spec = _limited_spec(a.spec, a.runs, scratch)
    print(f"bench: {SPECS[a.spec]} cut to {spec}, cores: {os.cpu_count()}, load average now: "
          f"{os.getloadavg()[0]:.2f}")

    prep = os.path.join(scratch, "prep")
    shutil.rmtree(prep, ignore_errors=True)
    subprocess.run([ipc, "sweep", spec, "--out", prep, "--prepare"], check=True, capture_output=True)
    lines = open(os.path.join(prep, "runs.jsonl")).read().splitlines(True)
    fmu_dir = json.load(open(os.path.join(prep, "sweep.json")))["fmu_dir"]

    # 1. native, one process
    best = None
    for _ in range(a.repeat):
        c0, t0 = _children_cpu(), time.perf_counter()
        p = subprocess.run([ipc, "sweep-batch", "--fmu-dir", fmu_dir], input="".join(lines).encode(),
                           capture_output=True, check=True)
        wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
        assert len(p.stdout.splitlines()) == len(lines)
        if best is None or wall < best[0]:
            best = (wall, cpu)
    print(_line("native ipc sweep-batch, 1 process", len(lines), best[0], best[1], 1,
                f" ({1e3 * best[0] / len(lines):.2f} ms per 10 s run)"))

    # 2. and 3. the sweep, in process and on N local workers
    modes = [("in-process", ["--in-process"], 1)] + [(f"--workers {w}", ["--workers", str(w)], w) for w in counts]
    for label, args, cores in modes:
        best = None
        for r in range(a.repeat):
            out = os.path.join(scratch, f"{label.strip('-').replace(' ', '')}-{r}")
            shutil.rmtree(out, ignore_errors=True)
            c0, t0 = _children_cpu(), time.perf_counter()
            subprocess.run([ipc, "sweep", spec, "--out", out, "--python", sys.executable, *args,
                            "--no-report", "--no-progress"], check=True, capture_output=True)
            total, cpu = time.perf_counter() - t0, _children_cpu() - c0
            t = json.load(open(os.path.join(out, "timing.json")))
            # CPU of the driver's process tree from the first submission to the last result
            # (timing.json), else of the whole command
            t.update(total_seconds=total, cpu_seconds_sweep=t.get("cpu_seconds") or cpu)
            if best is None or t["runs_per_second"] > best["runs_per_second"]:
                best = t
        print(_line(f"ipc sweep {label}", best["runs"], best["wall_seconds"], best["cpu_seconds_sweep"], cores,
                    f" (cluster start {best['cluster_start_seconds']:.1f} s, whole command "
                    f"{best['total_seconds']:.1f} s, {best['batches']} batches)"))
    print(f"bench: load average at the end: {os.getloadavg()[0]:.2f}")
    if not a.out:
        shutil.rmtree(scratch, ignore_errors=True)
    return 0
