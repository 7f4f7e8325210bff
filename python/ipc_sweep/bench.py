"""Benchmark: closed-loop runs per second per core for the 10 s, 1 kHz scenario, and the
scaling from 1 to 2 local Dask workers.

    .venv/bin/python -m ipc_sweep bench [--runs 2000] [--workers 1,2] [--repeat 1]

1. native: ``ipc sweep-batch`` alone on one core (the FMUs loaded once, every run instantiated,
   initialised and stepped 10 000 times through the FMI C API, metrics computed);
2. the whole sweep path, ``ipc sweep specs/bench.toml --workers N``: Dask local cluster, batches,
   results streamed to CSV. Rate = runs / (first submission .. last result); the cluster start is
   reported apart.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def main(a) -> int:
    ipc = a.ipc or os.path.join(ROOT, "target", "release", "ipc")
    spec = os.path.join(HERE, "specs", "bench.toml")
    scratch = a.out or tempfile.mkdtemp(prefix="ipc-sweep-bench-")
    os.makedirs(scratch, exist_ok=True)
    counts = [int(x) for x in a.workers.split(",")]
    print(f"bench: {spec}, {a.runs} runs per measurement, cores: {os.cpu_count()}, "
          f"load average now: {os.getloadavg()[0]:.2f}")

    # Prepare the run lines once (dry expansion into a scratch sweep).
    prep = os.path.join(scratch, "prep")
    shutil.rmtree(prep, ignore_errors=True)
    subprocess.run([ipc, "sweep", spec, "--out", prep, "--prepare"], check=True, capture_output=True)
    lines = open(os.path.join(prep, "runs.jsonl")).read().splitlines(True)[: a.runs]

    # 1. native, one process
    best_native = 0.0
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        p = subprocess.run([ipc, "sweep-batch"], input="".join(lines).encode(), capture_output=True, check=True)
        dt = time.perf_counter() - t0
        n = len(p.stdout.splitlines())
        assert n == len(lines), (n, len(lines))
        best_native = max(best_native, n / dt)
    print(f"native master, 1 process: {best_native:.1f} runs/s ({1e3 / best_native:.2f} ms per 10 s run)")

    # 2. the sweep with N local workers
    rates = {}
    for w in counts:
        best = None
        for r in range(a.repeat):
            d = os.path.join(scratch, f"w{w}-{r}")
            shutil.rmtree(d, ignore_errors=True)
            sub = os.path.join(d, "spec.toml")
            os.makedirs(d)
            # a SPEC limited to the requested number of runs
            text = open(spec).read().replace("points = 1000", f"points = {max(1, a.runs // 2)}")
            with open(sub, "w") as f:
                f.write(text)
            out = os.path.join(d, "out")
            t0 = time.perf_counter()
            subprocess.run([ipc, "sweep", sub, "--out", out, "--python", sys.executable, "--workers", str(w),
                            "--no-report", "--no-progress"], check=True, capture_output=True)
            total = time.perf_counter() - t0
            t = json.load(open(os.path.join(out, "timing.json")))
            t["total_seconds"] = total
            if best is None or t["runs_per_second"] > best["runs_per_second"]:
                best = t
        rates[w] = best
        print(f"ipc sweep --workers {w}: {best['runs']} runs in {best['wall_seconds']:.2f} s = "
              f"{best['runs_per_second']:.1f} runs/s, {best['runs_per_second'] / w:.1f} runs/s per worker "
              f"(cluster start {best['cluster_start_seconds']:.1f} s, whole command {best['total_seconds']:.1f} s, "
              f"{best['batches']} batches)")
    if 1 in rates and 2 in rates:
        s = rates[2]["runs_per_second"] / rates[1]["runs_per_second"]
        print(f"scaling 1 -> 2 workers: x{s:.2f} (linear: x2; {2 / s:.2f}x from linear)")
    if not a.out:
        shutil.rmtree(scratch, ignore_errors=True)
    return 0
