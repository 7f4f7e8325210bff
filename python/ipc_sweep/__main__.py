"""Command line of the sweep driver (normally started by ``ipc sweep``)."""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ipc_sweep")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run (or resume) the sweep prepared in DIR by `ipc sweep`")
    r.add_argument("dir")
    r.add_argument("--ipc", required=True, help="the ipc binary (runs `ipc sweep-batch` on the workers)")
    r.add_argument("--scheduler", help="address of an existing Dask scheduler, tcp://HOST:PORT")
    r.add_argument("--workers", type=int, help="worker processes of the local cluster (default: one per core)")
    r.add_argument("--in-process", action="store_true", help="no Dask: run the batches in this process")
    r.add_argument("--batch-seconds", type=float, default=1.0, help="target work per batch (default 1 s)")
    r.add_argument("--no-report", action="store_true")
    r.add_argument("--no-progress", action="store_true")

    rep = sub.add_parser("report", help="(re)write DIR/report.html from the results so far")
    rep.add_argument("dir")

    b = sub.add_parser("bench", help="runs per second per core: native, in process, on 1 and 2 local workers")
    b.add_argument("--ipc", default=None, help="the ipc binary (default: target/release/ipc of the checkout, $IPC_BIN)")
    b.add_argument("--spec", choices=["mix", "lengths"], default="mix",
                   help="mix: lengths 0.25-0.5 m x cart masses 1.2-3.6 kg (default); lengths: 0.30-0.45 m")
    b.add_argument("--runs", type=int, default=2000, help="runs per measurement (default 2000)")
    b.add_argument("--out", default=None, help="scratch directory (default: a temporary one)")
    b.add_argument("--workers", default="1,2", help="local worker counts to measure (default 1,2)")
    b.add_argument("--repeat", type=int, default=1, help="measurements per worker count; the best is kept")

    a = p.parse_args(argv)
    if a.command == "run":
        from .driver import run

        return run(a.dir, a.ipc, scheduler=a.scheduler, workers=a.workers, in_process=a.in_process,
                   batch_seconds=a.batch_seconds, report=not a.no_report, progress=not a.no_progress)
    if a.command == "report":
        from .report import write_report

        print(write_report(a.dir))
        return 0
    if a.command == "bench":
        from .bench import main as bench

        return bench(a)
    return 2


if __name__ == "__main__":
    sys.exit(main())
