//! Hardware I/O for the IPC controller FMU: everything between the control law and a real rig.
//!
//! * [`protocol`]: the versioned frame format (docs/protocol.md): COBS framing, CRC-32, keyed
//!   frames (version 2).
//! * [`auth`]: the pre-shared key of a keyed link and its HMAC-SHA-256 frame tags.
//! * [`transport`]: UDP and serial (raw termios) transports, pseudo-terminal pairs.
//! * [`listen`]: the rig's end of a link (UDP or a pty pair) and the URL a controller opens.
//! * [`backend`]: the controller's side of the link: open from a URL, one exchange per step,
//!   real-time pacing, link fault detection and counters.
//! * [`safety`]: the supervisor that latches faults into the safe state and re-arms on request.
//! * [`estimator`]: velocity estimation from encoder positions.
//!
//! The rig emulator (a rig made of the plant physics, for testing without hardware) is the crate
//! `ipc-rig-emulator`, so that the controller FMU does not link the plant physics.
//!
//! Nothing here knows about FMI; `ipc-controller-fmi2` glues it to the control law.

pub mod auth;
pub mod backend;
pub mod estimator;
pub mod listen;
pub mod protocol;
pub mod safety;
pub mod transport;

pub use auth::{KeyError, RigKey};
pub use backend::{fault, Counters, Exchange, ParameterError, RigConfig, RigLink, Sample};
pub use estimator::VelocityEstimator;
pub use safety::{Limits, Note, Supervisor};
pub use transport::{Endpoint, OpenError};
