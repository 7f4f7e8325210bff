//! Generic FMI export layer: a version-neutral core with an FMI 2.0 and an FMI 3.0 front-end,
//! each with Co-Simulation, and Model Exchange for models that declare it.
//!
//! An FMU crate declares its variables once ([`declare_variables!`]), implements [`Model`]
//! (physics and variable handling only), and calls [`export_fmi2!`] or [`export_fmi3!`] (one per
//! library) to get every C function of that version. [`core`] holds everything both versions
//! share, once: the state machine, argument checks, logging, FMU state save/restore and
//! serialisation, and the Model Exchange logic. [`fmi2`] and [`fmi3`] hold each version's C
//! types, C functions and `modelDescription.xml`.
//!
//! The crate keeps its name and its FMI 2.0 module paths (`fmi_export::instance`, `::abi`,
//! ...) until the crates are renamed together.

pub mod core;
pub mod fmi2;
pub mod fmi3;

pub use crate::core::{instance, logger, model_exchange, state, values, variables};
pub use crate::fmi2::{abi, binding, description, documentation};

pub use instance::{EventUpdate, Interface, Model, Phase, SetupError, StateAccessRefused, StepFailure};
pub use logger::Logger;
pub use state::{StateError, StateReader, StateWriter};
pub use values::Values;

/// What an FMU crate needs in scope to declare variables and its model info.
pub mod prelude {
    pub use crate::variables::{
        Causality::*, DefaultExperiment, EnumItem, EnumType, Initial, Kind, ModelExchange, ModelInfo, Start, Unit,
        Variability::*, Variable,
    };
    pub use crate::{
        EventUpdate, Logger, Model, SetupError, StateAccessRefused, StateError, StateReader, StateWriter, StepFailure,
        Values,
    };
}
