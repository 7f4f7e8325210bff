"""The worker side: one batch of runs through ``ipc sweep-batch``.

``run_batch`` executes on a Dask worker (or in the driver with ``--in-process``). It pipes the
batch's run lines into ``ipc sweep-batch``, which loads the two FMUs once and simulates every run,
and returns the parsed result lines. The simulation runs in a child process, so an FMU that
crashes takes down only that child: the batch is then re-run one run at a time, and a run that
crashes on its own is reported with outcome ``error`` instead of stopping the sweep.

This module is shipped to the scheduler and the workers by value (``ByValue``, cloudpickle), so
they need dask and distributed but not ipc_sweep nor this repository. With ``--scheduler`` the
ipc binary and the FMUs travel too (``ShipTools``): a worker on another machine needs neither.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import threading
import time

try:  # only the Dask side needs them; --in-process runs without distributed
    import cloudpickle
    from distributed.diagnostics.plugin import WorkerPlugin
except Exception:  # pragma: no cover
    cloudpickle = None
    WorkerPlugin = object

SHIP_PREFIX = "ipc-sweep-tools-"


class BatchError(RuntimeError):
    """``ipc sweep-batch`` could not run at all (missing binary, unreadable FMUs, bad input)."""


# Threads inside ByValue's own cloudpickle.dumps (there the object pickles as a plain instance).
_PICKLING: set = set()


class ByValue:
    """A callable that travels by value at every hop, driver -> scheduler -> worker.

    distributed pickles a task graph with plain pickle first, which names a function by its module
    (``ipc_sweep.worker.run_batch``); the scheduler, which unpickles the graph, and the workers
    would then have to import ipc_sweep. This object instead reduces to ``cloudpickle.loads(b)``,
    where ``b`` holds the object, its class and the function with the module code they use, by
    value (the driver calls ``cloudpickle.register_pickle_by_value`` on this module; on a host
    without ipc_sweep cloudpickle pickles the rebuilt code by value by itself). The unpickled
    object is a ByValue again, so the scheduler's re-pickling for a worker keeps it by value.
    """

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, *args, **kwargs):
        return self.fn(*args, **kwargs)

    def __reduce_ex__(self, protocol):
        me = threading.get_ident()
        if me in _PICKLING:
            return object.__reduce_ex__(self, protocol)
        _PICKLING.add(me)
        try:
            blob = cloudpickle.dumps(self, protocol=protocol)
        finally:
            _PICKLING.discard(me)
        return cloudpickle.loads, (blob,)


class ShipTools(WorkerPlugin):
    """Writes the ipc binary and the FMUs into the worker's local directory once."""

    name = "ipc-sweep-tools"

    def __init__(self, key: str, files: dict[str, bytes]):
        self.key = key
        self.files = files

    def setup(self, worker):
        target = os.path.join(worker.local_directory, SHIP_PREFIX + self.key)
        if os.path.isdir(target):
            return
        tmp = f"{target}.tmp-{os.getpid()}"
        os.makedirs(os.path.join(tmp, "fmu"), exist_ok=True)
        for name, data in self.files.items():
            path = os.path.join(tmp, name)
            with open(path, "wb") as f:
                f.write(data)
            if name == "ipc":
                os.chmod(path, 0o755)
        try:
            os.rename(tmp, target)
        except OSError:  # another process of this worker got there first
            pass


class IgnoreSigint(WorkerPlugin):
    """Local workers leave Ctrl-C to the driver, which then closes the cluster in order."""

    name = "ipc-sweep-ignore-sigint"

    def setup(self, worker):
        import signal

        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except ValueError:  # not the main thread of the worker process
            pass


class Interrupted(RuntimeError):
    """The batch's ipc process was stopped by Ctrl-C or a termination signal."""


def _tools(tools: dict) -> tuple[str, str]:
    if "shipped" in tools:
        from distributed import get_worker

        d = os.path.join(get_worker().local_directory, SHIP_PREFIX + tools["shipped"])
        return os.path.join(d, "ipc"), os.path.join(d, "fmu")
    return tools["ipc"], tools["fmu_dir"]


def _sweep_batch(ipc: str, fmu_dir: str, payload: str, timeout: float):
    """(results or None, message)."""
    try:
        p = subprocess.run(
            [ipc, "sweep-batch", "--fmu-dir", fmu_dir],
            input=payload.encode(),
            capture_output=True,
            timeout=timeout,
        )
    except FileNotFoundError:
        raise BatchError(f"no ipc binary at {ipc} on {socket.gethostname()}") from None
    except subprocess.TimeoutExpired:
        return None, f"ipc sweep-batch did not finish within {timeout:.0f} s"
    if p.returncode != 0:
        err = p.stderr.decode(errors="replace").strip()
        if p.returncode > 0 and err.startswith("ipc: "):
            # ipc's own error (it exits 2 with a message): not a crash of one run
            raise BatchError(err)
        if p.returncode in (-2, -15):
            raise Interrupted(f"ipc sweep-batch stopped by signal {-p.returncode}")
        how = f"signal {-p.returncode}" if p.returncode < 0 else f"exit status {p.returncode}"
        return None, f"ipc sweep-batch ended with {how}" + (f": {err[-500:]}" if err else "")
    return [json.loads(line) for line in p.stdout.decode().splitlines() if line.strip()], ""


def _error_result(run_id: int, message: str) -> dict:
    return {"id": run_id, "outcome": "error", "error": message}


def run_batch(lines: list[str], tools: dict) -> dict:
    """Run ``lines`` (lines of runs.jsonl) and return ``{"results": [...], "seconds": s, ...}``
    with one result per line, in order."""
    ipc, fmu_dir = _tools(tools)
    ids = [json.loads(line)["id"] for line in lines]
    timeout = float(tools.get("timeout", 600.0))
    t0 = time.perf_counter()
    results, message = _sweep_batch(ipc, fmu_dir, "".join(lines), timeout)
    isolated = False
    if results is None or [r.get("id") for r in results] != ids:
        # A crash or a short answer: run each run alone, so that one bad run costs only itself.
        isolated = True
        results = []
        per_run = max(30.0, timeout / max(1, len(lines)) * 4)
        for line, run_id in zip(lines, ids):
            one, msg = _sweep_batch(ipc, fmu_dir, line, per_run)
            if one is not None and len(one) == 1 and one[0].get("id") == run_id:
                results.append(one[0])
            else:
                results.append(_error_result(run_id, msg or message or "ipc sweep-batch gave no result"))
    return {
        "results": results,
        "seconds": time.perf_counter() - t0,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "isolated": isolated,
    }
