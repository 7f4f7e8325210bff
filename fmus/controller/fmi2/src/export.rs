//! The FMI 2.0 co-simulation C functions of IPC_Controller: the model (`ipc_controller_model`) behind the
//! generic export layer. This crate is what the FMU's shared library is built from; the
//! `ipc` binary links the model only, never these symbols.

pub use ipc_controller_model::*;

fmi_export::export_fmi2!(ControllerFmu);
pub use fmi2_c_abi as c_abi;
