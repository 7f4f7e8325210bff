"""Robustness sweeps of the inverted-pendulum closed loop on Dask.

``ipc sweep SPEC --out DIR`` checks and expands the SPEC (Rust), then runs
``python -m ipc_sweep run DIR``: the driver (driver.py) distributes batches of runs to Dask
workers, each batch simulated by ``ipc sweep-batch`` through the two FMUs (worker.py); results
stream into DIR/results.csv or DIR/results.parquet/ (store.py) with a progress bar
(progress.py), and DIR/report.html holds the stability maps (report.py).

    python -m ipc_sweep run DIR --ipc target/release/ipc [--scheduler ADDR | --workers N | --in-process]
    python -m ipc_sweep report DIR
    python -m ipc_sweep bench [--runs N]
"""
