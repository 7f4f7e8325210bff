"""``ipc sweep --scheduler`` on a cluster the project did not start (issue 14).

The scheduler and two workers are separate processes started with ``dask scheduler`` and
``dask worker``, as a user of a cluster would, with their working directory outside the
repository and without PYTHONPATH:

* from the project's .venv (the setup of the issue's report);
* from a second virtual environment that holds only python/cluster-requirements.txt (the pinned
  dask and distributed and what they need; no ipc_sweep, no repository), made once and kept in
  target/venv-worker-KEY, KEY from the pins and the Python version.

In both, one worker is killed (SIGKILL to it and its nanny) in the middle of the sweep: every run
is then in the results exactly once, and each result row is byte for byte the row of the same run
on the local cluster. A worker whose dask differs from the driver's is named before any run.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import pytest

from test_sweep import LONG_SPEC, by_id, count_rows, ipc_bin, read_rows, sweep_cmd, total_runs, wait_for, write_spec  # noqa: F401

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
CLUSTER_REQUIREMENTS = REPO_ROOT / "python" / "cluster-requirements.txt"
VENV_BIN = pathlib.Path(sys.executable).parent


def clean_env() -> dict:
    """The environment of a cluster process: nothing that points into the repository."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if p and not p.startswith(str(REPO_ROOT)))
    return env


@pytest.fixture(scope="session")
def worker_venv() -> pathlib.Path:
    """A virtual environment with only the cluster pins, built once per pin set (~30 s)."""
    key = hashlib.sha256(CLUSTER_REQUIREMENTS.read_bytes() + sys.version.encode()).hexdigest()[:12]
    venv = REPO_ROOT / "target" / f"venv-worker-{key}"
    done = venv / "complete"
    if not done.exists():
        shutil.rmtree(venv, ignore_errors=True)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        p = subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "--disable-pip-version-check",
                            "-r", str(CLUSTER_REQUIREMENTS)], capture_output=True, text=True)
        if p.returncode != 0:
            pytest.fail(f"cannot build the worker venv {venv}: {p.stderr[-2000:]}", pytrace=False)
        done.write_text(CLUSTER_REQUIREMENTS.read_text())
    return venv / "bin"


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes, each in its own session (so that a kill
    reaches a worker's nanny and its worker process together), run in ``cwd``."""

    def __init__(self, bin_dir: pathlib.Path, cwd: pathlib.Path):
        self.bin = bin_dir
        self.cwd = cwd
        self.env = clean_env()
        self.scheduler = None
        self.workers = []
        self.address = None

    def _popen(self, args, log):
        return subprocess.Popen(args, cwd=self.cwd, env=self.env, stdout=subprocess.DEVNULL,
                                stderr=open(self.cwd / log, "w"), start_new_session=True)

    def start(self, n_workers: int, worker_cmd=None, nanny=True):
        sched_file = self.cwd / "scheduler.json"
        self.scheduler = self._popen([str(self.bin / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                      "--no-dashboard", "--scheduler-file", str(sched_file)], "scheduler.log")
        wait_for(lambda: sched_file.exists() and sched_file.read_text().strip(), 60, "the scheduler")
        self.address = wait_for(lambda: json.loads(sched_file.read_text()).get("address"), 10, "its address")
        for i in range(n_workers):
            cmd = worker_cmd or [str(self.bin / "dask"), "worker"]
            self.workers.append(self._popen(
                [*cmd, self.address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1",
                 "--name", f"w{i}", "--local-directory", str(self.cwd / f"w{i}"), *([] if nanny else ["--no-nanny"])],
                f"worker{i}.log"))
        from distributed import Client

        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(n_workers, timeout=90)
        return self.address

    def kill_worker(self, i: int):
        os.killpg(self.workers[i].pid, signal.SIGKILL)
        self.workers[i].wait(timeout=10)

    def log(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()[-3000:]}" for p in sorted(self.cwd.glob("*.log")))

    def stop(self):
        for proc in [*self.workers, self.scheduler]:
            if proc is not None and proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for proc in [*self.workers, self.scheduler]:
            if proc is None:
                continue
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)


@pytest.fixture
def outside(tmp_path_factory) -> pathlib.Path:
    d = tmp_path_factory.mktemp("cluster")
    assert REPO_ROOT not in d.parents, f"{d} is inside the repository"
    return d


@pytest.fixture(scope="module")
def local_reference(ipc_bin, tmp_path_factory):
    """LONG_SPEC (500 runs) on the local cluster: the rows every other cluster must reproduce."""
    d = tmp_path_factory.mktemp("sweep_local_ref")
    spec = write_spec(d, LONG_SPEC)
    p = subprocess.run(sweep_cmd(ipc_bin, spec, d / "out", "--workers", "2", "--no-report", "--no-progress"),
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return spec, d / "out"


def result_lines(out) -> tuple[bytes, list[bytes]]:
    header, *rows = (pathlib.Path(out) / "results.csv").read_bytes().splitlines(keepends=True)
    return header, sorted(rows)


def sweep_with_a_killed_worker(ipc_bin, spec, out, cluster: Cluster):
    proc = subprocess.Popen(sweep_cmd(ipc_bin, spec, out, "--scheduler", cluster.address, "--batch-seconds", "0.1",
                                      "--no-report", "--no-progress"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for(lambda: count_rows(out) >= 40 or proc.poll() is not None, 120, "the first results")
        assert proc.poll() is None, proc.communicate()[1] + cluster.log()
        cluster.kill_worker(0)
        done_at_kill = count_rows(out)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err + cluster.log()
    assert done_at_kill < total_runs(out), "the sweep ended before the kill"
    return err


@pytest.mark.parametrize("environment", ["project venv", "worker venv"])
def test_cluster_started_outside_the_checkout(ipc_bin, local_reference, outside, environment, request):
    spec, ref = local_reference
    if environment == "worker venv":
        bin_dir = request.getfixturevalue("worker_venv")
        # the point of this environment: nothing of the project in it
        p = subprocess.run([str(bin_dir / "python"), "-c", "import ipc_sweep"], cwd=outside, env=clean_env(),
                           capture_output=True, text=True)
        assert p.returncode != 0 and "No module named 'ipc_sweep'" in p.stderr, p.stderr
    else:
        bin_dir = VENV_BIN
    cluster = Cluster(bin_dir, outside)
    out = outside / "results"
    try:
        cluster.start(2)
        err = sweep_with_a_killed_worker(ipc_bin, spec, out, cluster)
        shipped = list((outside / "w1").rglob("ipc-sweep-tools-*/ipc"))
        assert shipped, "the ipc binary and FMUs were not shipped to the surviving worker"
    finally:
        cluster.stop()
    assert "ModuleNotFoundError" not in cluster.log(), cluster.log()
    timing = json.loads((out / "timing.json").read_text())
    assert timing["mode"] == "scheduler" and timing["workers_lost"] >= 1, (timing, err)
    # every run exactly once, each row the local cluster's, byte for byte
    by_id(read_rows(out))
    header, rows = result_lines(out)
    want_header, want_rows = result_lines(ref)
    assert header == want_header
    assert len(rows) == len(want_rows) == total_runs(out)
    assert rows == want_rows, [r for r in rows if r not in set(want_rows)][:3]


def test_a_worker_with_another_dask_is_named_before_any_run(ipc_bin, outside):
    """A worker that reports dask 2026.7.0 (its version lookup patched; everything else is the
    project's): the sweep stops before its first batch and names the worker and both versions."""
    fake = ("import sys, distributed.versions as v\n"
            "real = v._version_cached\n"
            "v._version_cached = lambda pkg: '2026.7.0' if pkg == 'dask' else real(pkg)\n"
            "from distributed.cli.dask_worker import main\n"
            "sys.argv[0] = 'dask-worker'\n"
            "main()\n")
    spec = write_spec(outside, "[plant]\npendulum_length = [0.3, 0.4]\n")
    cluster = Cluster(VENV_BIN, outside)
    out = outside / "results"
    try:
        cluster.start(1, worker_cmd=[sys.executable, "-c", fake], nanny=False)  # the patch in this process
        p = subprocess.run(sweep_cmd(ipc_bin, spec, out, "--scheduler", cluster.address, "--no-progress"),
                           capture_output=True, text=True, timeout=120)
    finally:
        cluster.stop()
    assert p.returncode != 0, p.stderr
    assert "does not match this driver" in p.stderr, p.stderr
    assert "worker tcp://127.0.0.1:" in p.stderr and "dask 2026.7.0 (driver: 2026.8.0)" in p.stderr, p.stderr
    assert "cluster-requirements.txt" in p.stderr, p.stderr
    assert count_rows(out) == 0, "runs were made on the mismatched cluster"


def test_version_differences_are_named_per_host():
    """The comparison itself: Python by minor version, the packages exactly, every host named."""
    sys.path.insert(0, str(REPO_ROOT / "python"))
    from ipc_sweep.driver import version_mismatches

    def host(python, dask="2026.8.0", distributed="2026.8.0"):
        return {"packages": {"python": python, "dask": dask, "distributed": distributed,
                             "cloudpickle": "3.1.3", "msgpack": "1.2.4"}}

    versions = {"client": host("3.11.7.final.0"), "scheduler": host("3.11.2.final.0"),
                "workers": {"tcp://a:1": host("3.11.7.final.0"), "tcp://b:2": host("3.12.1.final.0", distributed="2026.7.1"),
                            "tcp://c:3": "UNKNOWN"}}
    problems = version_mismatches(versions)
    assert problems == ["worker tcp://b:2 has python 3.12 (driver: 3.11), distributed 2026.7.1 (driver: 2026.8.0)",
                        "worker tcp://c:3 did not report its versions ('UNKNOWN')"], problems
    assert version_mismatches(versions, only_workers={"tcp://a:1"}) == []
    versions["scheduler"]["packages"]["dask"] = None
    assert version_mismatches(versions, only_workers=set()) == []
    assert "the scheduler has dask missing (driver: 2026.8.0)" in version_mismatches(versions)


def test_the_package_builds_as_a_wheel_with_its_specs(tmp_path):
    """`pip install ./python` works from the sources alone: the wheel holds the modules and the
    SPECs, and names the pinned dependencies."""
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--disable-pip-version-check", "--no-deps",
                        "-w", str(tmp_path), str(REPO_ROOT / "python")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    import zipfile

    (wheel,) = tmp_path.glob("ipc_sweep-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for n in ("ipc_sweep/__main__.py", "ipc_sweep/driver.py", "ipc_sweep/worker.py", "ipc_sweep/specs/bench_mix.toml"):
        assert n in names, names
    meta = next(n for n in names if n.endswith("METADATA"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    for pin in ("dask==2026.8.0", "distributed==2026.8.0", "cloudpickle==3.1.3"):
        assert f"Requires-Dist: {pin}" in text, text


def test_the_package_pins_are_the_cluster_pins():
    """pyproject.toml and cluster-requirements.txt cannot drift apart: a driver installed with
    `pip install ./python` and a cluster built from cluster-requirements.txt match."""
    import tomllib

    deps = tomllib.loads((REPO_ROOT / "python" / "pyproject.toml").read_text())["project"]["dependencies"]
    cluster = {line.split("==")[0].lower(): line.strip() for line in CLUSTER_REQUIREMENTS.read_text().splitlines()
               if line.strip() and not line.startswith("#")}
    for d in deps:
        name, _, version = d.partition("==")
        assert version, f"{d}: not an exact pin"
        assert cluster.get(name.lower()) == d, f"pyproject {d}, cluster-requirements {cluster.get(name.lower())}"
