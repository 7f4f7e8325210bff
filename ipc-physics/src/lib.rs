//! Physics of the high-friction inverted pendulum on a cart (IPC).
//!
//! The model is the point-mass cart-pendulum of the reference paper (eq. 3, with the corrected
//! eq. 2 of `shared/reference/NOTES.md`), extended by the rail friction the paper measured,
//! true stick-slip, optional viscous cart friction, viscous pivot damping, rail end stops and a
//! sensor model, and, each off by default, a physical pendulum (inertia about its centre of
//! mass), Stribeck friction, a cart spring, quadratic drag of cart and pendulum, a constant cart
//! force, drive saturation and a first-order drive lag. `theta = 0` is upright; positive `theta` tilts the bob towards `+x`.
//!
//! Nothing here knows about FMI: the FMU crates wrap [`Plant`].

pub mod actuator;
pub mod dynamics;
pub mod friction;
pub mod integrator;
pub mod parameters;
pub mod plant;
pub mod sensor;

pub use actuator::{Actuator, ActuatorParams, DriveForce};
pub use dynamics::{PlantParams, State};
pub use friction::RailFriction;
pub use integrator::Method;
pub use parameters::{check_range, ParameterError, PhysicalParams, PARAMETERS};
pub use plant::{EndStops, Mode, ModeUpdate, Plant, StepError, StepGrid, StepStats, Steps};
pub use sensor::SensorModel;
