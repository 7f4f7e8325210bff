//! Robustness sweeps over plant and controller parameters, each run a closed-loop co-simulation
//! through IPC_Plant.fmu and IPC_Controller.fmu.
//!
//! * [`model`]: what the FMUs declare (read from their model descriptions); a SPEC is checked
//!   against it before any run.
//! * [`spec`]: the SPEC language (TOML): grids, seeded random sampling, `same_as`, scenario and
//!   metrics; expanded into runs.
//! * [`rng`]: the value-stable random generator of the sampling.
//! * [`plan`]: the sweep folder (manifest, runs, SPEC), written once the SPEC is accepted.
//! * [`lock`]: one sweep at a time in a folder (DIR/sweep.lock).
//! * [`scheduler`]: the `--scheduler` address, checked before anything is written.
//! * [`batch`]: what a worker does with a batch of runs (`ipc sweep-batch`).
//! * [`driver`]: the Python driver's checks, its command line and the hand-over of the lock.
//!
//! The distribution on Dask is the Python package's job; `ipc sweep` writes the runs and starts it.

pub mod batch;
pub mod driver;
pub mod lock;
pub mod model;
pub mod plan;
pub mod rng;
pub mod scheduler;
pub mod spec;
