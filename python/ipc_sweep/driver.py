"""The sweep driver: distributes the runs of DIR/runs.jsonl on Dask and streams the results.

``ipc sweep SPEC --out DIR`` writes DIR/sweep.json and DIR/runs.jsonl, then starts this driver.
It skips the runs already in DIR's results (``--resume``), cuts the rest into batches sized by
the measured run time (about ``--batch-seconds`` of simulation each, and never so few batches
that a worker idles at the end), keeps two batches per worker thread in flight, and appends each
batch's rows to the results as soon as it arrives.

Distribution: a ``LocalCluster`` on 127.0.0.1 with one single-threaded worker process per core
(nothing to start by hand), or an existing cluster with ``--scheduler tcp://HOST:PORT`` (the ipc
binary and the FMUs are then shipped to the workers, and the task code travels by value, so the
cluster needs only the pinned dask and distributed of python/cluster-requirements.txt; the driver
checks those versions on the scheduler and every worker before a run). A worker that dies loses
only the batches it held: the scheduler gives them to another worker (up to
``distributed.scheduler.allowed-failures`` deaths per batch; beyond that the driver resubmits the
batch itself, twice). ``--in-process`` runs the same batches one after the other without Dask.

One sweep per directory: the driver holds DIR/sweep.lock (flock) until it exits, handed over by
``ipc sweep`` across its exec or taken here; a second driver on the same DIR is refused.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import math
import os
import signal
import sys
import time
import uuid
from dataclasses import dataclass

from . import worker as worker_mod
from .progress import Progress
from .store import open_store

INFLIGHT_PER_THREAD = 2
MAX_BATCH = 5000
DRIVER_RESUBMITS = 2


@dataclass
class Run:
    id: int
    point: int
    controller: str
    values: list
    line: str


LOCK_FILE = "sweep.lock"          # the same file ipc_sweep::lock (Rust) takes
LOCK_FD_ENV = "IPC_SWEEP_LOCK_FD"  # set by `ipc sweep`, which execs this driver holding the lock


def lock_directory(directory: str) -> int:
    """Hold DIR/sweep.lock (flock, exclusive) until this process exits, or refuse: two sweeps
    in one directory would run and record every pending run twice. ``ipc sweep`` hands over the
    lock it took (its descriptor survives the exec); started directly, the driver takes it."""
    path = os.path.join(directory, LOCK_FILE)
    handed = os.environ.pop(LOCK_FD_ENV, None)
    if handed is not None:
        try:
            fd = int(handed)
            mine, there = os.fstat(fd), os.stat(path)
            if (mine.st_dev, mine.st_ino) == (there.st_dev, there.st_ino):
                os.set_inheritable(fd, False)  # not into the workers, which may outlive a stop
                return fd
        except (ValueError, OSError):
            pass
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        pid = os.read(fd, 64).decode(errors="replace").strip() or "unknown"
        os.close(fd)
        raise SystemExit(f"sweep: another sweep is running in {directory} (it holds the lock {path}, PID {pid}); "
                         f"two sweeps into one directory would run every pending run twice: wait for it to finish "
                         f"(or stop it: kill {pid}), or choose another --out") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def load_manifest(directory: str) -> dict:
    path = os.path.join(directory, "sweep.json")
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError:
        raise SystemExit(f"sweep: {path} not found: start the sweep with `ipc sweep SPEC --out {directory}`") from None


def load_runs(directory: str) -> list[Run]:
    runs = []
    with open(os.path.join(directory, "runs.jsonl")) as f:
        for line in f:
            if line.strip():
                d = json.loads(line)
                runs.append(Run(d["id"], d["point"], d["controller"], d["values"], line if line.endswith("\n") else line + "\n"))
    return runs


def result_row(run: Run, result: dict, metrics: list[str]) -> list:
    return [run.id, run.point, run.controller, *run.values, result.get("outcome"), *[result.get(m) for m in metrics]]


class Interrupted(Exception):
    pass


def _on_sigterm(signum, frame):
    raise KeyboardInterrupt


class SyncCancelRace(logging.Filter):
    """Drops the one record of a race in distributed's ``utils.sync`` on Ctrl-C.

    ``sync`` runs a coroutine on the client's loop thread and, when the waiting thread gets a
    KeyboardInterrupt, schedules a ``cancel`` callback that reads the coroutine's future. An
    interrupt that comes before the coroutine has made that future (its first ``gen.moment``)
    makes ``cancel`` raise a NameError on the loop thread, which tornado logs with its traceback
    (distributed 2026.8.0; ``tests/python/test_sweep.py`` reproduces it). The interrupt itself
    goes on as usual and the driver closes the client and cluster, so nothing is lost but a
    traceback printed over the interruption's message; every other record passes.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if not isinstance(exc, NameError) or exc.name != "future":
            return True
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        code = tb.tb_frame.f_code if tb is not None else None
        return not (code is not None and code.co_name == "cancel"
                    and code.co_filename.replace(os.sep, "/").endswith("distributed/utils.py"))


class Batcher:
    """Cuts the pending runs into batches of about ``seconds`` of work each."""

    def __init__(self, pending: list[Run], steps: int, seconds: float):
        self.pending = list(reversed(pending))  # pop() from the end = lowest id first
        self.seconds = seconds
        self.per_run = max(1e-4, steps * 1.0e-6)  # first guess: 1 us per step, both FMUs
        self.measured = False

    def __bool__(self):
        return bool(self.pending)

    def learn(self, n_runs: int, seconds: float):
        if n_runs <= 0 or seconds <= 0:
            return
        x = seconds / n_runs
        self.per_run = x if not self.measured else 0.7 * self.per_run + 0.3 * x
        self.measured = True

    def take(self, threads: int) -> list[Run]:
        n = max(1, int(self.seconds / self.per_run))
        # Enough batches that the last ones spread over every worker.
        n = min(n, max(1, math.ceil(len(self.pending) / (2 * max(1, threads)))), MAX_BATCH)
        out = [self.pending.pop() for _ in range(min(n, len(self.pending)))]
        return out


def _ship(ipc: str, fmu_dir: str) -> tuple[str, dict]:
    files = {"ipc": open(ipc, "rb").read()}
    for n in ("IPC_Plant.fmu", "IPC_Controller.fmu"):
        files[f"fmu/{n}"] = open(os.path.join(fmu_dir, n), "rb").read()
    h = hashlib.sha256()
    for k in sorted(files):
        h.update(k.encode())
        h.update(files[k])
    return h.hexdigest()[:16], files


def _write_json(path: str, obj):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1)
    os.replace(tmp, path)


def _threads(client) -> tuple[int, dict]:
    info = client.scheduler_info(n_workers=-1)
    workers = info.get("workers", {})
    return sum(w.get("nthreads", 1) for w in workers.values()), workers


# What must be equal on the driver, the scheduler and every worker: the task code is pickled by
# value (bytecode: same Python minor version), dask and distributed speak their own protocol.
MATCHED_PACKAGES = ("python", "dask", "distributed", "cloudpickle", "msgpack")


def _comparable(package: str, version) -> str | None:
    if version is None:
        return None
    if package == "python":  # "3.11.7.final.0": bytecode changes with the minor version
        return ".".join(str(version).split(".")[:2])
    return str(version)


def version_mismatches(versions: dict, only_workers=None) -> list[str]:
    """What on the cluster differs from this driver, as sentences (empty: all match).
    ``versions`` is ``Client.get_versions()``; ``only_workers`` limits the check to those."""
    mine = versions["client"]["packages"]
    hosts = [] if only_workers is not None else [("the scheduler", versions["scheduler"])]
    for addr, v in sorted((versions.get("workers") or {}).items()):
        if only_workers is None or addr in only_workers:
            hosts.append((f"worker {addr}", v))
    out = []
    for who, v in hosts:
        if not isinstance(v, dict) or "packages" not in v:
            out.append(f"{who} did not report its versions ({v!r:.200})")
            continue
        theirs = v["packages"]
        diffs = []
        for pkg in MATCHED_PACKAGES:
            a, b = _comparable(pkg, mine.get(pkg)), _comparable(pkg, theirs.get(pkg))
            if a != b:
                diffs.append(f"{pkg} {b or 'missing'} (driver: {a or 'missing'})")
        if diffs:
            out.append(f"{who} has " + ", ".join(diffs))
    return out


def check_cluster_versions(client, only_workers=None):
    """Stops the sweep, naming every difference, when the cluster's dask/distributed/Python do not
    match this driver's; nothing has run yet (or, for workers joining later, nothing on them)."""
    problems = version_mismatches(client.get_versions(), only_workers)
    if problems:
        raise SystemExit(
            "sweep: the Dask cluster does not match this driver (" + sys.executable + "):\n  "
            + "\n  ".join(problems)
            + "\ninstall python/cluster-requirements.txt of this checkout (the same pins) with the driver's "
              "Python version on the scheduler and worker hosts (README, 'Sweeps on a cluster')")


def _tree_cpu_seconds() -> float | None:
    """CPU time used so far by this process and everything it started (local workers, ipc
    sweep-batch), finished children included; None without psutil."""
    try:
        import psutil
    except ImportError:
        return None
    total = 0.0
    me = psutil.Process()
    for p in [me, *me.children(recursive=True)]:
        try:
            t = p.cpu_times()
        except psutil.Error:  # ended meanwhile: its time is in its parent's children_* now
            continue
        total += t.user + t.system + t.children_user + t.children_system
    return total


def run(directory: str, ipc: str, scheduler: str | None = None, workers: int | None = None,
        in_process: bool = False, batch_seconds: float = 1.0, report: bool = True,
        progress: bool = True) -> int:
    directory = os.path.abspath(directory)
    m = load_manifest(directory)
    lock_directory(directory)  # before the results are opened; held until exit
    runs = load_runs(directory)
    if len(runs) != m["runs"]:
        raise SystemExit(f"sweep: {directory}/runs.jsonl has {len(runs)} runs, sweep.json says {m['runs']}")
    by_id = {r.id: r for r in runs}
    metrics = m["metrics"]
    store = open_store(directory, m["format"], m["columns"], m.get("item_columns", []))
    done_list = store.done_ids()
    done = set(done_list)
    if store.repaired_bytes:
        print(f"sweep: cut a torn last line ({store.repaired_bytes} bytes) from {store.path}", file=sys.stderr)
    if len(done) != len(done_list):
        print(f"sweep: warning: {store.path} holds {len(done_list) - len(done)} duplicate rows", file=sys.stderr)
    stray = done - set(by_id)
    if stray:
        raise SystemExit(f"sweep: {store.path} holds run ids that are not in this sweep (e.g. {min(stray)})")
    pending = [r for r in runs if r.id not in done]
    if done:
        print(f"sweep: resuming: {len(done)} of {len(runs)} runs done, {len(pending)} to go", file=sys.stderr)

    bar = Progress(len(runs), len(done), enabled=progress)
    batcher = Batcher(pending, m["steps"], batch_seconds)
    fmu_dir = m["fmu_dir"]
    timeout = max(600.0, 50 * batch_seconds)
    stats = {"batches": 0, "batch_seconds": 0.0, "isolated_batches": 0, "workers_lost": 0, "resubmitted": 0}
    session_runs = 0
    # CPU time of the driver's process tree between the first submission and the last result:
    # on a local cluster or in process every process of the sweep is in that tree.
    local_cpu = not scheduler
    cpu_marks = [None, None]
    t_first = None
    t_last = None

    def accept(batch: list[Run], res: dict):
        nonlocal session_runs, t_last
        results = res["results"]
        rows = []
        for run_, r in zip(batch, results):
            if r.get("id") != run_.id:
                raise RuntimeError(f"batch answer out of order: run {run_.id} got result {r.get('id')}")
            if run_.id in done:
                continue  # never twice
            done.add(run_.id)
            rows.append(result_row(run_, r, metrics))
        if rows:
            store.append(rows)
        session_runs += len(rows)
        stats["batches"] += 1
        stats["batch_seconds"] += res["seconds"]
        stats["isolated_batches"] += bool(res.get("isolated"))
        batcher.learn(len(batch), res["seconds"])
        t_last = time.monotonic()
        cpu_marks[1] = _tree_cpu_seconds() if local_cpu else None
        bar.update(len(rows))

    old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    sync_race = SyncCancelRace()
    logging.getLogger("tornado.application").addFilter(sync_race)
    client = cluster = None
    mode = "in-process" if in_process else ("scheduler" if scheduler else "local")
    t_start = time.monotonic()
    cluster_seconds = 0.0
    n_threads = 1
    interrupted = False
    try:
        if not pending:
            pass
        elif in_process:
            tools = {"ipc": ipc, "fmu_dir": fmu_dir, "timeout": timeout}
            bar.workers = 1
            bar.start()
            t_first = time.monotonic()
            cpu_marks[0] = _tree_cpu_seconds() if local_cpu else None
            while batcher:
                batch = batcher.take(1)
                accept(batch, worker_mod.run_batch([r.line for r in batch], tools))
        else:
            try:
                import cloudpickle
                import dask
                from distributed import Client, LocalCluster, as_completed
            except ImportError as e:
                raise SystemExit(f"sweep: {e.name} is missing in {sys.executable}: run `bash scripts/setup.sh --install` "
                                 f"(tests/python/requirements.txt pins dask and distributed), or use --in-process")

            # Ship the worker code by value: the scheduler and the workers need dask and
            # distributed, not ipc_sweep nor this repository (worker.ByValue).
            cloudpickle.register_pickle_by_value(worker_mod)
            task = worker_mod.ByValue(worker_mod.run_batch)
            if scheduler:
                try:
                    client = Client(scheduler, timeout="30s")
                except OSError as e:
                    raise SystemExit(f"sweep: cannot reach the Dask scheduler at {scheduler}: {e}") from None
                try:
                    client.wait_for_workers(1, timeout=120)
                except Exception:
                    raise SystemExit(f"sweep: no Dask worker joined {client.scheduler.address} within 120 s")
                check_cluster_versions(client)
                key, files = _ship(ipc, fmu_dir)
                client.register_plugin(worker_mod.ShipTools(key, files), name=f"ipc-sweep-tools-{key}")
                tools = {"shipped": key, "timeout": timeout}
            else:
                n = workers or os.cpu_count() or 1
                # Workers spawned while SIGINT is ignored keep ignoring it (and so do the ones a
                # nanny restarts, through IgnoreSigint): Ctrl-C is the driver's to handle.
                old_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
                try:
                    # Less housekeeping on the local workers, whose thread only waits for ipc:
                    # no statistical profiler (a stack sample every 10 ms), memory and system
                    # monitors at 1-2 s instead of 0.1-0.5 s (idle 2-worker cluster: about 11 -> 8 %
                    # of a core).
                    with dask.config.set({"distributed.scheduler.allowed-failures": 3,
                                          "distributed.worker.profile.enabled": False,
                                          "distributed.worker.memory.monitor-interval": "1s",
                                          "distributed.admin.system-monitor.interval": "2s"}):
                        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                               host="127.0.0.1", scheduler_port=0, dashboard_address=None,
                                               protocol="tcp", silence_logs=logging.ERROR)
                finally:
                    signal.signal(signal.SIGINT, old_int)
                client = Client(cluster)
                client.register_plugin(worker_mod.IgnoreSigint(), name="ipc-sweep-ignore-sigint")
                tools = {"ipc": ipc, "fmu_dir": fmu_dir, "timeout": timeout}
            try:
                client.wait_for_workers(1, timeout=120)
            except Exception:
                raise SystemExit(f"sweep: no Dask worker joined {client.scheduler.address} within 120 s")
            cluster_seconds = time.monotonic() - t_start
            n_threads, known = _threads(client)
            checked = set(known)
            try:
                pids = client.run(os.getpid)
            except Exception:
                pids = {}
            _write_json(os.path.join(directory, "cluster.json"), {
                "mode": mode,
                "scheduler": client.scheduler.address,
                "driver_pid": os.getpid(),
                "workers": [{"address": a, "pid": pids.get(a), "name": w.get("name"), "nthreads": w.get("nthreads")}
                            for a, w in known.items()],
            })
            bar.workers = len(known)
            bar.start()
            t_first = time.monotonic()
            cpu_marks[0] = _tree_cpu_seconds() if local_cpu else None
            ac = as_completed()
            inflight = {}
            tries = {}
            last_check = time.monotonic()

            def submit(batch, attempt=0):
                fut = client.submit(task, [r.line for r in batch], tools,
                                    key=f"ipc-sweep-batch-{batch[0].id}-{uuid.uuid4().hex[:8]}",
                                    retries=2, pure=False)
                inflight[fut.key] = (batch, fut)
                tries[fut.key] = attempt
                ac.add(fut)

            while batcher or inflight:
                while batcher and len(inflight) < INFLIGHT_PER_THREAD * max(1, n_threads):
                    submit(batcher.take(n_threads))
                fut = next(ac)
                batch, _ = inflight.pop(fut.key)
                attempt = tries.pop(fut.key)
                if fut.status == "error":
                    exc = fut.exception()
                    if type(exc).__name__ == "KilledWorker" and attempt < DRIVER_RESUBMITS:
                        stats["resubmitted"] += 1
                        bar.note = f"batch at run {batch[0].id} killed workers; resubmitted"
                        submit(batch, attempt + 1)
                        continue
                    raise SystemExit(f"sweep: a batch failed (runs {batch[0].id}..{batch[-1].id}): "
                                     f"{type(exc).__name__}: {exc}")
                accept(batch, fut.result())
                fut.release()
                now = time.monotonic()
                if now - last_check > 1.0:
                    last_check = now
                    n_threads, current = _threads(client)
                    lost = set(known) - set(current)
                    if lost:
                        stats["workers_lost"] += len(lost)
                        bar.note = f"{stats['workers_lost']} worker(s) lost, their batches retried"
                        print(f"\nsweep: worker {', '.join(sorted(lost))} left; its batches go to other workers",
                              file=sys.stderr)
                    joined = set(current) - checked
                    if joined and scheduler:
                        check_cluster_versions(client, only_workers=joined)
                        checked |= joined
                    known = current
                    bar.workers = len(current)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        store.close()
        signal.signal(signal.SIGTERM, old_term)
        if client is not None:
            try:
                client.close(timeout=5)
            except Exception:
                pass
        if cluster is not None:
            try:
                cluster.close(timeout=10)
            except Exception:
                pass
        logging.getLogger("tornado.application").removeFilter(sync_race)

    if interrupted:
        bar.finish()
        print(f"sweep: interrupted: {len(done)} of {len(runs)} runs are in {store.path}; "
              f"continue with `ipc sweep {m.get('spec_file', 'SPEC')} --out {directory} --resume`", file=sys.stderr)
        return 130

    if pending:
        bar.finish()
    wall = (t_last - t_first) if (t_first and t_last) else 0.0
    cpu_seconds = (cpu_marks[1] - cpu_marks[0]) if None not in cpu_marks else None
    timing = {
        "mode": mode,
        "workers": bar.workers,
        "threads": n_threads if not in_process else 1,
        "runs": session_runs,
        "wall_seconds": wall,
        "runs_per_second": session_runs / wall if wall > 0 else None,
        "cluster_start_seconds": cluster_seconds,
        "steps_per_run": m["steps"],
        "cpu_seconds": cpu_seconds,
        "runs_per_cpu_second": session_runs / cpu_seconds if cpu_seconds else None,
        **stats,
    }
    if session_runs:
        _write_json(os.path.join(directory, "timing.json"), timing)
        rate = timing["runs_per_second"] or 0.0
        per = rate / max(1, timing["threads"])
        print(f"sweep: {session_runs} runs in {wall:.2f} s: {rate:.1f} runs/s on {timing['threads']} worker "
              f"thread(s), {per:.1f} runs/s per worker ({mode}; cluster start {cluster_seconds:.1f} s)",
              file=sys.stderr)
    missing = [r.id for r in runs if r.id not in done]
    if missing:
        raise SystemExit(f"sweep: {len(missing)} runs have no result (e.g. run {missing[0]})")
    print(f"sweep: all {len(runs)} runs in {store.path}", file=sys.stderr)
    if report:
        from .report import write_report

        path = write_report(directory)
        print(f"sweep: report {path}", file=sys.stderr)
    return 0
