//! The FMI 3.0 C functions of IPC_Controller (Co-Simulation and Model Exchange): the model
//! (`ipc_controller_model`) behind the export layer's FMI 3.0 front-end. This crate is what the
//! FMI 3.0 FMU's shared library is built from; `ipc-controller-fmi2` builds the FMI 2.0 one.

pub use ipc_controller_model::*;

fmi_export::export_fmi3!(ControllerFmu);
pub use fmi3_c_abi as c_abi;
