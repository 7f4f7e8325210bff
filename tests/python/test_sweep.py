"""``ipc sweep``: robustness sweeps on Dask (issue 6).

* a small sweep (30 runs) gives identical results on the local Dask cluster, in one process, and
  on an existing cluster reached with ``--scheduler`` (a scheduler and a worker started here, on
  127.0.0.1, the ipc binary and the FMUs shipped to the worker);
* a sweep run equals the same run hand-wired in fmpy (conftest.ClosedLoop, scheme zero_delay,
  the exchange order of ipc_sim::closed_loop), metric by metric, bit for bit;
* a worker killed mid-sweep: the sweep still finishes, every run exactly once;
* the whole sweep killed (SIGKILL to its process group, with a torn last line left in the
  results), then ``--resume``: no run lost, none duplicated, none redone;
* bad SPECs are refused before any run starts, with a message naming the field, and nothing is
  written; ``--resume`` refuses a changed SPEC.

Needs target/release/ipc (``cargo build --release -p ipc-cli``) and the FMUs in target/fmu; the
driver runs with this interpreter (``--python sys.executable``), which needs dask and distributed.
"""

from __future__ import annotations

import csv
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

from conftest import ClosedLoop, SspParameter, SspParameterSet

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
IPC_BIN = pathlib.Path(os.environ.get("IPC_BIN", REPO_ROOT / "target" / "release" / "ipc"))

SMALL_SPEC = """
[sweep]
name = "small"
controllers = ["SMC", "AFSMC"]

[plant]
pendulum_length = { range = [0.3, 0.8], points = 5 }
friction_scale = [0.0, 1.0, 2.0]
x_noise_amplitude = 0.001

[metrics]
x_limit = 1.0
"""  # 15 points x 2 controllers = 30 runs

# 500 runs of 10 s, enough to kill something in the middle.
LONG_SPEC = """
[sweep]
name = "long"

[plant]
pendulum_length = { range = [0.3, 0.6], points = 25 }
friction_scale = { range = [0.0, 1.5], points = 10 }
"""

# For tests that interrupt a sweep and never finish it: long enough (4000 runs, some 30 s at
# 125 runs/s on 2 workers) that a quiet machine cannot finish before the interruption.
INTERRUPTED_SPEC = """
[sweep]
name = "interrupted"

[plant]
pendulum_length = { range = [0.3, 0.6], points = 100 }
friction_scale = { range = [0.0, 1.5], points = 20 }
"""

STEP, STOP = 1e-3, 10.0
SETTLED_THETA, SETTLED_X, LATE = 0.01, 0.02, 2.0


@pytest.fixture(scope="session")
def ipc_bin():
    if not IPC_BIN.is_file():
        pytest.fail(f"{IPC_BIN} not found: build it with `cargo build --release -p ipc-cli`", pytrace=False)
    return IPC_BIN


def write_spec(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def sweep_cmd(ipc, spec, out, *args):
    return [str(ipc), "sweep", str(spec), "--out", str(out), "--python", sys.executable, *args]


def run_sweep(ipc, spec, out, *args, timeout=180):
    p = subprocess.run(sweep_cmd(ipc, spec, out, *args), capture_output=True, text=True, timeout=timeout)
    return p


def read_rows(out):
    with open(pathlib.Path(out) / "results.csv", newline="") as f:
        return list(csv.reader(f))


def by_id(rows):
    """{run_id: row} with each id once (asserted)."""
    header, body = rows[0], rows[1:]
    k = header.index("run_id")
    ids = [int(r[k]) for r in body]
    dup = {i for i in ids if ids.count(i) > 1}
    assert not dup, f"runs recorded more than once: {sorted(dup)[:10]}"
    return {int(r[k]): r for r in body}


def count_rows(out):
    p = pathlib.Path(out) / "results.csv"
    if not p.exists():
        return 0
    return max(0, p.read_bytes().count(b"\n") - 1)


@pytest.fixture(scope="module")
def small_in_process(ipc_bin, tmp_path_factory):
    """The small sweep in one process (no Dask): the reference."""
    d = tmp_path_factory.mktemp("sweep_small")
    spec = write_spec(d, SMALL_SPEC)
    p = run_sweep(ipc_bin, spec, d / "inproc", "--in-process")
    assert p.returncode == 0, p.stderr
    return spec, d / "inproc"


def test_local_cluster_and_one_process_agree(ipc_bin, small_in_process, tmp_path):
    spec, ref = small_in_process
    p = run_sweep(ipc_bin, spec, tmp_path / "local", "--workers", "2")
    assert p.returncode == 0, p.stderr
    local, inproc = read_rows(tmp_path / "local"), read_rows(ref)
    assert local[0] == inproc[0]
    a, b = by_id(local), by_id(inproc)
    assert sorted(a) == list(range(30)), sorted(a)
    assert a == b, [i for i in a if a[i] != b[i]][:5]
    timing = json.loads((tmp_path / "local" / "timing.json").read_text())
    assert timing["mode"] == "local" and timing["workers"] == 2, timing
    cluster = json.loads((tmp_path / "local" / "cluster.json").read_text())
    assert cluster["scheduler"].startswith("tcp://127.0.0.1:"), cluster
    # the outcomes span the map: some runs settle, some fail
    outcomes = {r[inproc[0].index("outcome")] for r in inproc[1:]}
    assert "settled" in outcomes and outcomes & {"fell", "off_rail"}, outcomes


def test_report_has_maps_for_both_controllers_and_the_paper_cases(small_in_process):
    _, out = small_in_process
    html = (out / "report.html").read_text()
    assert "Stability maps" in html and "Failure boundary" in html and "Margins through the nominal point" in html
    assert html.count("<svg") >= 6
    for c in ("SMC", "AFSMC"):
        assert f">{c}</text>" in html, c
    for case in ("friction", "length"):
        assert f">{case}</text>" in html or f", {case}</text>" in html or f">{case}," in html, case
    assert "nominal, noise" in html  # the two coincide on a length x friction map


def test_report_outcome_bars_have_the_outcome_legend(small_in_process):
    _, out = small_in_process
    html = (out / "report.html").read_text()
    section = html.split("<h2>Outcomes along each parameter</h2>", 1)[1].split("<h2>", 1)[0]
    sys.path.insert(0, str(REPO_ROOT / "python"))
    from ipc_sweep import report as R

    for o in R.OUTCOMES:
        assert f">{R.E(R.OUTCOME_TEXT[o])}</text>" in section, o


def test_cost_maps_tell_failed_cells_from_cells_without_a_value():
    """A cell whose runs all failed and one whose runs stayed up without settling are drawn with
    different patterns, each named in the key under the colour bar (only the kinds drawn); the
    caption, "log scale" included, ends inside its SVG."""
    import re

    sys.path.insert(0, str(REPO_ROOT / "python"))
    from ipc_sweep import report as R

    xa = R.Axis({"field": "a", "kind": "real", "grid": [1.0, 2.0, 3.0]}, [])
    ya = R.Axis({"field": "b", "kind": "real", "grid": [0.0, 1.0]}, [])

    def row(a, b, outcome, settling):
        return {"controller": "SMC", "a": a, "b": b, "outcome": outcome, "settling_time": settling}

    rows = [row(1.0, 0.0, "settled", 2.0), row(2.0, 0.0, "up", None), row(3.0, 0.0, "fell", None),
            row(1.0, 1.0, "settled", 3.0), row(2.0, 1.0, "off_rail", None), row(3.0, 1.0, "error", None),
            row(2.0, 1.0, "fell", None)]
    used = set()
    svg = R.cost_map(rows, xa, ya, "SMC", "settling_time", 2.0, 3.0, False, used)
    assert used == {"failed", "no_value"}
    assert svg.count('fill="url(#hatch-failed)"') == 3, svg
    assert svg.count('fill="url(#hatch-novalue)"') == 1, svg
    bar = R.colour_bar(2.0, 300.0, True, "settling time [s]", "settling time", used)
    assert "log scale" in bar and "every run failed" in bar and "no settling time" in bar, bar
    width = float(re.search(r'<svg[^>]* width="([\d.]+)"', bar).group(1))
    texts = re.findall(r'<text x="([\d.]+)" y="[\d.]+" font-size="(\d+)" text-anchor="start"[^>]*>([^<]*)</text>', bar)
    assert len(texts) == 3, texts
    for x, size, text in texts:
        # DejaVu Sans: under 0.62 em per character on average
        assert float(x) + 0.62 * int(size) * len(text) <= width, f"{text!r} is cut off at {width} px"
    only_failed = R.colour_bar(2.0, 3.0, False, "settling time [s]", "settling time", {"failed"})
    assert "every run failed" in only_failed and "no settling time" not in only_failed
    assert "hatched: none" not in bar + only_failed


def test_existing_cluster_via_scheduler_option(ipc_bin, small_in_process, tmp_path):
    """A scheduler and a worker started here (127.0.0.1) stand for an existing cluster; the worker
    gets the ipc binary and the FMUs shipped, and the results equal the in-process ones."""
    spec, ref = small_in_process
    sched_file = tmp_path / "scheduler.json"
    env = dict(os.environ)
    procs = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(sched_file)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True))
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), "the scheduler did not start"
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1",
             "--no-dashboard", "--host", "127.0.0.1", "--local-directory", str(tmp_path / "worker")],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True))
        p = run_sweep(ipc_bin, spec, tmp_path / "remote", "--scheduler", address)
        assert p.returncode == 0, p.stderr
        # (the worker removes its directory when it stops)
        shipped = list((tmp_path / "worker").rglob("ipc-sweep-tools-*/ipc"))
        assert shipped, "the ipc binary and FMUs were not shipped to the worker"
    finally:
        for proc in reversed(procs):
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
    assert by_id(read_rows(tmp_path / "remote")) == by_id(read_rows(ref))
    assert json.loads((tmp_path / "remote" / "timing.json").read_text())["mode"] == "scheduler"


# --------------------------------------------------------------------------
# One sweep run against fmpy
# --------------------------------------------------------------------------

def rust_metrics(tr):
    """ipc_sim::metrics plus the sweep's max |x|, |theta|, in the same order of operations."""
    t = [float(v) for v in tr.t]
    x = [float(v) for v in tr.x]
    th = [float(v) for v in tr.theta]
    F = [float(v) for v in tr.F]
    n = len(t)
    t_end = t[-1]
    settling = None
    for i in range(n - 1, -1, -1):
        if abs(th[i]) < SETTLED_THETA and abs(x[i]) < SETTLED_X:
            settling = t[i]
        else:
            break
    if settling is not None and settling > t_end - LATE:
        settling = None

    def integral(v, f):
        return sum(0.5 * (t[i + 1] - t[i]) * (f(v[i]) + f(v[i + 1])) for i in range(n - 1))

    def late(v):
        m = 0.0
        for ti, vi in zip(t, v):
            if ti >= t_end - LATE:
                m = max(m, abs(vi))
        return m

    def max_abs(v):
        m = 0.0
        for vi in v:
            if abs(vi) > m:
                m = abs(vi)
        return m

    return {
        "stayed_up": all(abs(a) < math.pi / 2 for a in th),
        "settled": settling is not None,
        "settling_time": settling,
        "iae_x": integral(x, abs),
        "iae_theta": integral(th, abs),
        "peak_force": max_abs(F),
        "effort": integral(F, lambda f: f * f),
        "chatter": sum(abs(F[i] - F[i - 1]) for i in range(1, n)),
        "max_abs_x": max_abs(x),
        "max_abs_theta": max_abs(th),
        "late_x": late(x),
        "late_theta": late(th),
        "saturated_points": int(sum(1 for s in tr.status if s != 0)),
    }


def test_a_sweep_run_equals_the_fmpy_loop(small_in_process, plant_slave, controller):
    _, out = small_in_process
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    rows = read_rows(out)
    header = rows[0]
    table = by_id(rows)
    # SMC and AFSMC at L = 0.55 m with the paper's friction and noise
    chosen = [r for r in runs if r["values"] == [0.55, 1.0]]
    assert len(chosen) == 2, [r["values"] for r in runs]
    loop = ClosedLoop(plant_slave, controller)
    for run in chosen:
        params = [SspParameter("controller", "algorithm", "Integer", run["algorithm"])]
        for comp, name, kind, value in run["set"]:
            params.append(SspParameter(comp, name, "Real" if kind == "real" else "Integer", value))
        pset = SspParameterSet(f"sweep run {run['id']}", None, "", params, {})
        tr = loop.run(pset, "zero_delay", stop_time=run["stop_time"], h=run["step"])
        want = rust_metrics(tr)
        row = dict(zip(header, table[run["id"]]))
        for k, v in want.items():
            got = row[k]
            if isinstance(v, bool):
                assert got == ("true" if v else "false"), (run["controller"], k, got, v)
            elif v is None:
                assert got == "", (run["controller"], k, got)
            elif isinstance(v, int):
                assert int(got) == v, (run["controller"], k, got, v)
            else:
                assert float(got) == v, f"{run['controller']} {k}: sweep {got}, fmpy {v!r}"


# --------------------------------------------------------------------------
# Failures: a dead worker, a killed sweep
# --------------------------------------------------------------------------

def wait_for(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.02)
    pytest.fail(f"timed out waiting for {what}")


def total_runs(out):
    return json.loads((pathlib.Path(out) / "sweep.json").read_text())["runs"]


def test_a_killed_worker_loses_only_its_batch(ipc_bin, tmp_path):
    spec = write_spec(tmp_path, LONG_SPEC)
    out = tmp_path / "out"
    proc = subprocess.Popen(sweep_cmd(ipc_bin, spec, out, "--workers", "2", "--batch-seconds", "0.1", "--no-report"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        cluster = wait_for(lambda: (out / "cluster.json").exists() and json.loads((out / "cluster.json").read_text()),
                           60, "the local cluster")
        wait_for(lambda: count_rows(out) >= 30, 60, "the first results")
        victim = cluster["workers"][0]["pid"]
        assert victim and victim != proc.pid, cluster
        os.kill(victim, signal.SIGKILL)
        done_at_kill = count_rows(out)
        _, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    total = total_runs(out)
    assert done_at_kill < total, "the sweep ended before the kill"
    assert proc.returncode == 0, err
    rows = by_id(read_rows(out))
    assert sorted(rows) == list(range(total))
    k = read_rows(out)[0].index("outcome")
    assert not [i for i, r in rows.items() if r[k] == "error"], "runs reported as errors"


def test_interrupted_sweep_resumes_without_losing_or_redoing_runs(ipc_bin, tmp_path):
    spec = write_spec(tmp_path, LONG_SPEC)
    out = tmp_path / "out"
    proc = subprocess.Popen(sweep_cmd(ipc_bin, spec, out, "--workers", "2", "--batch-seconds", "0.1", "--no-report"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_for(lambda: count_rows(out) >= 100, 90, "the first results")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver, the cluster and the batches, at once
        proc.wait(timeout=30)
    before = (out / "results.csv").read_bytes()
    before = before[: before.rfind(b"\n") + 1]
    done_before = len(by_id(read_rows(out)))
    total = total_runs(out)
    assert 0 < done_before < total
    # a write torn by the kill: half a row, no newline
    with open(out / "results.csv", "ab") as f:
        f.write(b"499,249,AFSMC,0.6,1.5,sett")

    p = run_sweep(ipc_bin, spec, out, "--resume", "--workers", "2")
    assert p.returncode == 0, p.stderr
    assert f"resuming: {done_before} of {total} runs done" in p.stderr, p.stderr
    assert "torn last line" in p.stderr
    after = (out / "results.csv").read_bytes()
    assert after.startswith(before), "rows written before the interruption changed"
    rows = by_id(read_rows(out))
    assert sorted(rows) == list(range(total))
    timing = json.loads((out / "timing.json").read_text())
    assert timing["runs"] == total - done_before, "finished runs were run again"
    assert (out / "report.html").exists()

    # resuming a finished sweep does no run and keeps the file
    p = run_sweep(ipc_bin, spec, out, "--resume", "--no-report")
    assert p.returncode == 0, p.stderr
    assert (out / "results.csv").read_bytes() == after


def test_sigint_stops_the_sweep_cleanly(ipc_bin, tmp_path):
    """Ctrl-C (SIGINT to the process group): exit status 130, a resume hint, no worker tracebacks.

    The sweep starts with SIGINT's default action, as from a terminal: a test run started in the
    background (`cmd &`, nohup) has SIGINT ignored, and an ignored signal is inherited, so the
    sweep would rightly not stop."""
    spec = write_spec(tmp_path, INTERRUPTED_SPEC)
    out = tmp_path / "out"
    proc = subprocess.Popen(sweep_cmd(ipc_bin, spec, out, "--workers", "2", "--batch-seconds", "0.1", "--no-report"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        wait_for(lambda: count_rows(out) >= 30, 90, "the first results")
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err, err
    by_id(read_rows(out))


SYNC_RACE = """
import io, logging, os, signal, sys, threading, time
sys.path.insert(0, sys.argv[1])
from distributed.utils import LoopRunner, sync
from ipc_sweep.driver import SyncCancelRace
log = io.StringIO()
tornado_log = logging.getLogger("tornado.application")
tornado_log.addHandler(logging.StreamHandler(log))
if sys.argv[2] == "filtered":
    tornado_log.addFilter(SyncCancelRace())
runner = LoopRunner(asynchronous=False)
runner.start()
async def forever():
    import asyncio
    await asyncio.sleep(60)
# The loop is kept busy, so the interrupt comes before sync's coroutine has made its future.
runner.loop.add_callback(time.sleep, 0.5)
threading.Timer(0.1, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
try:
    sync(runner.loop, forever)
except KeyboardInterrupt:
    pass
time.sleep(1.0)
try:
    raise RuntimeError("another error")
except RuntimeError:
    tornado_log.exception("another callback failed")
runner.stop()
print(log.getvalue())
"""


@pytest.mark.parametrize("filtered", [False, True])
def test_a_ctrl_c_at_the_start_of_a_dask_call_prints_no_traceback_but_others_do(filtered):
    """The race behind an intermittent traceback on Ctrl-C (distributed's ``sync`` cancelling a
    future its coroutine has not made yet, logged by tornado), made certain: the loop is busy
    when the interrupt comes. Without the driver's filter the NameError's traceback is printed
    (the race is real with the pinned distributed); with it that record is dropped and another
    error of the same logger still printed."""
    p = subprocess.run([sys.executable, "-c", SYNC_RACE, str(REPO_ROOT / "python"),
                        "filtered" if filtered else "plain"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert ("NameError" in p.stdout) != filtered, p.stdout
    assert "another callback failed" in p.stdout and "RuntimeError: another error" in p.stdout, p.stdout


# --------------------------------------------------------------------------
# Bad SPECs
# --------------------------------------------------------------------------

BAD_SPECS = [
    ("unknown parameter", "[plant]\npendulum_lenght = { range = [0.2, 0.5], points = 4 }\n",
     ["plant.pendulum_lenght", "did you mean pendulum_length"]),
    ("unknown controller parameter", "[controller]\nsmc_q = [4.0, 8.0]\n", ["controller.smc_q", "smc_Q"]),
    ("empty range", "[plant]\npendulum_length = { range = [0.5, 0.5], points = 4 }\n",
     ["plant.pendulum_length.range", "empty range"]),
    ("reversed range", "[plant]\nfriction_scale = { range = [2.0, 1.0], points = 3 }\n",
     ["plant.friction_scale.range", "empty range"]),
    ("empty list", "[plant]\ncart_mass = []\n", ["plant.cart_mass", "empty list"]),
    ("negative mass", "[plant]\ncart_mass = -2.1\n", ["plant.cart_mass", "must be > 0"]),
    ("negative mass in a range", "[plant]\npendulum_mass = { range = [-0.5, 1.0], points = 4 }\n",
     ["plant.pendulum_mass", "low bound", "must be > 0"]),
    ("negative mass drawn from a distribution",
     "[sweep]\nsampling = \"random\"\nsamples = 400\nseed = 1\n"
     "[plant]\ncart_mass = { distribution = \"normal\", mean = 1.0, std = 0.5 }\n",
     ["plant.cart_mass", "must be > 0"]),
    ("unknown distribution", "[sweep]\nsampling = \"random\"\nsamples = 4\nseed = 1\n"
     "[plant]\ncart_mass = { distribution = \"norml\", mean = 2.0, std = 0.1 }\n",
     ["plant.cart_mass.distribution", "did you mean"]),
    ("distribution on a grid", "[plant]\ncart_mass = { distribution = \"normal\", mean = 2.0, std = 0.1 }\n",
     ["plant.cart_mass.distribution", "sampling = \"random\""]),
    ("an output is not a parameter", "[plant]\ntheta = 0.1\n", ["plant.theta", "output"]),
    ("unknown item", "[plant]\nfriction_model = \"coulomb\"\n", ["plant.friction_model", "paper"]),
    ("unknown section", "[plnat]\ncart_mass = 2.0\n", ["plnat", "did you mean plant"]),
    ("unknown controller", "[sweep]\ncontrollers = [\"SMC\", \"PID\"]\n", ["sweep.controllers[1]", "PID"]),
    ("unknown metric", "[metrics]\nrecord = [\"iae_x\", \"overshoot\"]\n", ["metrics.record[1]", "overshoot"]),
    ("too short", "[scenario]\nstop_time = 1.5\n", ["scenario.stop_time"]),
    ("not TOML", "[plant\ncart_mass = 2\n", ["not valid TOML"]),
]


@pytest.mark.parametrize("what,text,needles", BAD_SPECS, ids=[b[0] for b in BAD_SPECS])
def test_bad_spec_is_refused_before_any_run(ipc_bin, tmp_path, what, text, needles):
    spec = write_spec(tmp_path, text)
    out = tmp_path / "out"
    t0 = time.monotonic()
    p = run_sweep(ipc_bin, spec, out, timeout=30)
    assert p.returncode != 0, f"{what}: accepted"
    for n in needles:
        assert n in p.stderr, f"{what}: {n!r} not in the message: {p.stderr}"
    assert str(spec) in p.stderr, p.stderr
    assert not out.exists(), f"{what}: {out} was written"
    assert time.monotonic() - t0 < 10


def test_resume_refuses_a_changed_spec_and_a_used_directory_needs_resume(ipc_bin, tmp_path):
    spec = write_spec(tmp_path, "[plant]\npendulum_length = [0.3, 0.4]\n")
    out = tmp_path / "out"
    p = run_sweep(ipc_bin, spec, out, "--prepare")
    assert p.returncode == 0, p.stderr
    assert (out / "sweep.json").exists() and not (out / "results.csv").exists()
    p = run_sweep(ipc_bin, spec, out)
    assert p.returncode != 0 and "--resume" in p.stderr, p.stderr
    changed = write_spec(tmp_path, "[plant]\npendulum_length = [0.3, 0.5]\n", "changed.toml")
    p = run_sweep(ipc_bin, changed, out, "--resume")
    assert p.returncode != 0 and "differ" in p.stderr, p.stderr
    assert not (out / "results.csv").exists()


def test_random_sampling_is_reproducible(ipc_bin, tmp_path):
    text = ("[sweep]\nsampling = \"random\"\nsamples = 25\nseed = 11\n"
            "[plant]\ncart_mass = { distribution = \"lognormal\", median = 2.1, sigma = 0.3 }\n"
            "pendulum_length = { range = [0.25, 0.6] }\n"
            "x_noise_amplitude = { distribution = \"normal\", mean = 0.002, std = 0.001, truncate = [0.0, 0.005] }\n")
    spec = write_spec(tmp_path, text)
    for d in ("a", "b"):
        p = run_sweep(ipc_bin, spec, tmp_path / d, "--prepare")
        assert p.returncode == 0, p.stderr
    a = (tmp_path / "a" / "runs.jsonl").read_text()
    assert a == (tmp_path / "b" / "runs.jsonl").read_text()
    runs = [json.loads(line) for line in a.splitlines()]
    assert len(runs) == 50
    for r in runs:
        mass, length, noise = r["values"]
        assert mass > 0 and 0.25 <= length < 0.6 and 0.0 <= noise <= 0.005, r["values"]


def test_parquet_results_equal_csv_and_resume(ipc_bin, small_in_process, tmp_path):
    """--format parquet (pyarrow, pinned in requirements.txt): a directory of part files with the
    CSV's values; a lost part is redone on --resume, nothing twice."""
    import pyarrow.parquet as pq
    spec, ref = small_in_process
    out = tmp_path / "pq"
    p = run_sweep(ipc_bin, spec, out, "--in-process", "--format", "parquet", "--batch-seconds", "0.05", "--no-report")
    assert p.returncode == 0, p.stderr
    parts = sorted((out / "results.parquet").glob("part-*.parquet"))
    assert len(parts) > 1

    def table():
        rows = []
        for part in sorted((out / "results.parquet").glob("part-*.parquet")):
            rows += pq.read_table(part).to_pylist()
        return rows

    rows = table()
    header = read_rows(ref)[0]
    want = by_id(read_rows(ref))
    assert sorted(r["run_id"] for r in rows) == sorted(want)
    for r in rows:
        w = dict(zip(header, want[r["run_id"]]))
        for k, v in r.items():
            if v is None:
                assert w[k] == "", (k, w[k])
            elif isinstance(v, bool):
                assert w[k] == ("true" if v else "false"), k
            elif isinstance(v, float):
                assert float(w[k]) == v, k
            else:
                assert str(v) == w[k], k
    lost = pq.read_table(parts[0]).num_rows
    parts[0].unlink()
    p = run_sweep(ipc_bin, spec, out, "--resume", "--in-process", "--no-report")
    assert p.returncode == 0, p.stderr
    assert f"{30 - lost} of 30 runs done" in p.stderr, p.stderr
    ids = [r["run_id"] for r in table()]
    assert sorted(ids) == list(range(30))


# --------------------------------------------------------------------------
# Boolean parameters
# --------------------------------------------------------------------------

BOOLEAN_SPEC = """
[sweep]
name = "booleans"
controllers = ["SMC"]

[plant]
cart_fixed = [false, true]
end_stops = [false, true]
rail_half_length = 0.75
"""  # 4 points x 1 controller


def test_boolean_parameters_are_swept_and_reach_the_fmu(ipc_bin, tmp_path, plant_slave, controller):
    """end_stops and cart_fixed as axes: the CSV holds true/false, and every run equals the same
    run hand-wired in fmpy with fmi2SetBoolean, metric by metric."""
    spec = write_spec(tmp_path, BOOLEAN_SPEC)
    out = tmp_path / "out"
    p = run_sweep(ipc_bin, spec, out, "--in-process")
    assert p.returncode == 0, p.stderr
    rows = read_rows(out)
    header = rows[0]
    assert header[3:5] == ["plant.cart_fixed", "plant.end_stops"], header
    table = {k: dict(zip(header, r)) for k, r in by_id(rows).items()}
    assert sorted((r["plant.cart_fixed"], r["plant.end_stops"]) for r in table.values()) == [
        ("false", "false"), ("false", "true"), ("true", "false"), ("true", "true")]
    at = {(r["plant.cart_fixed"], r["plant.end_stops"]): r for r in table.values()}
    # a free cart on an open rail settles; a clamped one cannot balance the pendulum; from
    # x0 = 0.7 m the cart reaches the end stop at 0.75 m and the impact changes the run
    assert at["false", "false"]["outcome"] == "settled", at
    assert at["true", "false"]["outcome"] == at["true", "true"]["outcome"] == "fell", at
    assert at["false", "true"]["effort"] != at["false", "false"]["effort"], at
    runs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    loop = ClosedLoop(plant_slave, controller)
    kinds = {"real": "Real", "integer": "Integer", "boolean": "Boolean"}
    for run in runs:
        params = [SspParameter("controller", "algorithm", "Integer", run["algorithm"])]
        for comp, name, kind, value in run["set"]:
            params.append(SspParameter(comp, name, kinds[kind], value))
        assert any(p.type == "Boolean" for p in params)
        pset = SspParameterSet(f"sweep run {run['id']}", None, "", params, {})
        want = rust_metrics(loop.run(pset, "zero_delay", stop_time=run["stop_time"], h=run["step"]))
        row = table[run["id"]]
        for k, v in want.items():
            got = row[k]
            if isinstance(v, bool):
                assert got == ("true" if v else "false"), (run["id"], k, got, v)
            elif v is None:
                assert got == "", (run["id"], k, got)
            elif isinstance(v, int):
                assert int(got) == v, (run["id"], k, got, v)
            else:
                assert float(got) == v, f"run {run['id']} {k}: sweep {got}, fmpy {v!r}"
    assert (out / "report.html").exists()


# --------------------------------------------------------------------------
# One sweep per directory; parquet needs pyarrow before anything is written
# --------------------------------------------------------------------------

def test_a_second_sweep_into_the_same_directory_is_refused(ipc_bin, tmp_path):
    """Two sweeps into one DIR would run every pending run twice: the second is refused with
    the lock file and the first one's PID named (`ipc sweep --resume`, and the driver started
    directly); once the first is gone, the folder is free again."""
    spec = write_spec(tmp_path, LONG_SPEC)
    out = tmp_path / "out"
    proc = subprocess.Popen(sweep_cmd(ipc_bin, spec, out, "--workers", "1", "--batch-seconds", "0.1", "--no-report"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for(lambda: count_rows(out) >= 10, 90, "the first results")
        lock = out / "sweep.lock"
        # ipc sweep execs the driver, which keeps the process (and the lock): the PID is proc's
        assert lock.read_text().strip() == str(proc.pid)
        p = run_sweep(ipc_bin, spec, out, "--resume", "--in-process", timeout=60)
        assert p.returncode != 0, "a second sweep ran"
        assert str(lock) in p.stderr and f"PID {proc.pid}" in p.stderr, p.stderr
        env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
        d = subprocess.run([sys.executable, "-m", "ipc_sweep", "run", str(out), "--ipc", str(ipc_bin), "--in-process"],
                           capture_output=True, text=True, timeout=60, env=env)
        assert d.returncode != 0 and str(lock) in d.stderr and f"PID {proc.pid}" in d.stderr, d.stderr
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    by_id(read_rows(out))  # no run recorded twice
    p = run_sweep(ipc_bin, spec, out, "--resume", "--workers", "1", "--no-report")
    assert p.returncode == 0, p.stderr
    assert sorted(by_id(read_rows(out))) == list(range(total_runs(out)))


def test_parquet_without_pyarrow_is_refused_before_anything_is_written(ipc_bin, tmp_path):
    shadow = tmp_path / "shadow" / "pyarrow"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ImportError('no pyarrow in this test')\n")
    spec = write_spec(tmp_path, SMALL_SPEC)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(shadow.parent))
    p = subprocess.run(sweep_cmd(ipc_bin, spec, out, "--format", "parquet", "--in-process"),
                       capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode != 0, "accepted without pyarrow"
    assert "--format parquet needs pyarrow" in p.stderr and "no pyarrow in this test" in p.stderr, p.stderr
    assert not out.exists(), f"{out} was written: {list(out.iterdir())}"


def test_a_law_s_own_gain_multiplies_only_its_runs(ipc_bin, tmp_path):
    """smc_Q = [4, 8, 16] with a 2-point plant axis: 6 SMC runs and 2 AFSMC runs (not 6), the
    AFSMC rows with an empty smc_Q; the report still draws both controllers."""
    spec = write_spec(tmp_path, "[plant]\npendulum_length = [0.3, 0.5]\n[controller]\nsmc_Q = [4.0, 8.0, 16.0]\n")
    out = tmp_path / "out"
    p = run_sweep(ipc_bin, spec, out, "--in-process")
    assert p.returncode == 0, p.stderr
    assert "(SMC 6, AFSMC 2) = 8 runs" in p.stderr, p.stderr
    rows = read_rows(out)
    header, body = rows[0], rows[1:]
    assert len(by_id(rows)) == 8
    q, c = header.index("controller.smc_Q"), header.index("controller")
    assert sorted(r[q] for r in body if r[c] == "SMC") == ["16.0", "16.0", "4.0", "4.0", "8.0", "8.0"]
    assert [r[q] for r in body if r[c] == "AFSMC"] == ["", ""]
    assert (out / "report.html").exists()


def test_report_numbers_case_labels_and_axes():
    """The sweep report's pieces, without a sweep: numbers by the Rust reports' rules, the case
    labels clear of every marker and of each other (nominal and noise share a point next to
    length), angles in degrees, histograms with both axes labelled."""
    import re

    sys.path.insert(0, str(REPO_ROOT / "python"))
    from ipc_sweep import report as R

    assert [R.fmt(v) for v in (104000.4, 2.28e-4, 0.13962634, 2.054, 0.0, None)] == \
        ["104000", "2.28e-4", "0.140", "2.05", "0", "–"]
    lengths = [0.15 + k * 0.75 / 9 for k in range(10)]
    xa = R.Axis({"field": "plant.pendulum_length", "unit": "m", "kind": "real", "grid": lengths}, [])
    ya = R.Axis({"field": "plant.friction_scale", "kind": "real", "grid": [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]}, [])
    at = lambda l, f: {"plant.pendulum_length": l, "plant.friction_scale": f}  # noqa: E731
    cases = [{"id": "nominal", "coords": at(0.3729, 0.0)}, {"id": "noise", "coords": at(0.3729, 0.0)},
             {"id": "friction", "coords": at(0.3729, 1.0)}, {"id": "length", "coords": at(0.5, 0.0)}]
    svg = R.Svg(500, 400)
    R.mark_cases(svg, xa, ya, cases, R.ML, R.MT)
    text = "".join(svg.parts)
    markers = [(float(x), float(y)) for x, y in re.findall(r'<circle cx="([\d.]+)" cy="([\d.]+)" r="5.5"', text)]
    labels = re.findall(r'<text x="([\d.-]+)" y="([\d.-]+)" font-size="11" text-anchor="(\w+)"[^>]*>([^<]*)</text>', text)
    assert len(markers) == 3 and sorted(l[3] for l in labels) == ["friction", "length", "nominal, noise"], text
    boxes = []
    for x, y, anchor, s in labels:
        x, y, w = float(x), float(y), 6.0 * len(s)  # DejaVu Sans Bold at 11 px: < 6.8 px per character
        left = {"start": x, "end": x - w, "middle": x - w / 2}[anchor]
        boxes.append((left, y - 10, left + w, y + 1, s))
    apart = lambda a, b: a[2] < b[0] or a[0] > b[2] or a[3] < b[1] or a[1] > b[3]  # noqa: E731
    for b in boxes:
        for mx, my in markers:
            assert apart(b, (mx - 5.5, my - 5.5, mx + 5.5, my + 5.5)), f"label {b[4]!r} covers the marker at {mx}, {my}"
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert apart(a, b), f"labels {a[4]!r} and {b[4]!r} overlap"

    angle = R.Axis({"field": "controller.angle_limit", "unit": "rad", "kind": "real", "grid": [0.5, 1.0]}, [])
    assert angle.label == "controller.angle_limit [deg]" and [t for _, t in angle.ticks()] == ["28.6", "57.3"]
    rows = [{"controller": c, "outcome": "settled", "late_theta": 0.001 * k} for c in ("SMC", "AFSMC") for k in range(1, 9)]
    h = R.histogram(rows, "late_theta", "late |θ| (last 2 s) [deg]", ["SMC", "AFSMC"], R.DEG)
    assert "share of runs [%]" in h and h.count("late |θ| (last 2 s) [deg]") == 2, h
    assert ">0.458<" in h, "x ticks in degrees (max 0.008 rad = 0.458°)"


def test_a_law_ignores_the_other_law_s_parameters(new_controller, controller):
    """What lets a sweep run AFSMC once for all values of smc_Q: through the controller FMU, a
    law's force does not change, bit for bit, when any parameter named for the other law
    changes, while at least one of its own parameters does change it (the check can fail)."""
    reals = [v for v in controller.md.modelVariables if v.causality == "parameter" and v.type == "Real"]
    laws = {"SMC": "smc_", "AFSMC": "afsmc_"}

    def other(v):
        start = float(v.start)
        return 1.5 * start if start != 0 else 0.5

    def forces(alg, extra):
        inst = new_controller()
        inst.slave.setupExperiment(startTime=0.0)
        inst.set({"algorithm": controller.enum_value("algorithm", alg), **extra})
        inst.slave.enterInitializationMode()
        inst.slave.exitInitializationMode()
        out = []
        for k in range(300):
            t = k * 1e-3
            inst.set_reals(["x", "x_dot", "theta", "theta_dot"],
                           [0.7 * math.cos(t), -0.1, 0.14 * math.cos(3 * t), -0.3 + t])
            out.append(inst.reals(["F"])[0])
            inst.slave.doStep(t, 1e-3)
        inst.free()
        return out

    for alg, prefix in laws.items():
        base = forces(alg, {})
        foreign = [v for v in reals if any(v.name.startswith(p) for a, p in laws.items() if a != alg)]
        own = [v for v in reals if v.name.startswith(prefix)]
        assert foreign and own, (alg, [v.name for v in reals])
        for v in foreign:
            assert forces(alg, {v.name: other(v)}) == base, f"{alg} depends on {v.name}"
        assert any(forces(alg, {v.name: other(v)}) != base for v in own), f"{alg}: none of its own gains matters"
