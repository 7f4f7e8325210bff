//! What an FMU declares, read from the `modelDescription.xml` inside the `.fmu` the sweep will
//! run: the variable names, causality, type, start value, bounds and enumeration items. The sweep
//! checks a SPEC against this before any run starts. The reader is the workspace's one
//! ([`ipc_package::description`]), shared with the SSP writer.

pub use ipc_package::description::{parse, read_fmu, DescriptionError, FmuError, Kind, Model, Var};
