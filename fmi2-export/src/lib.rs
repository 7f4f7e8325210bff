//! Generic FMI 2.0 export layer: Co-Simulation, and Model Exchange for models that declare it.
//!
//! An FMU crate declares its variables once ([`declare_variables!`]), implements [`Model`]
//! (physics and variable handling only), and calls [`export_fmi2!`] to get every C function of
//! the standard. This crate holds everything else, once: the state machine, argument checks,
//! logging, FMU state save/restore and serialisation, and `modelDescription.xml`.

pub mod abi;
pub mod binding;
pub mod description;
pub mod documentation;
pub mod instance;
pub mod logger;
pub mod model_exchange;
pub mod state;
pub mod values;
pub mod variables;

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
