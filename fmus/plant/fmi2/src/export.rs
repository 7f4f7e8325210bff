//! The FMI 2.0 co-simulation C functions of IPC_Plant: the model (`ipc_plant_model`) behind the
//! generic export layer. This crate is what the FMU's shared library is built from; the
//! `ipc` binary links the model only, never these symbols.

pub use ipc_plant_model::*;

fmi_export::export_fmi2!(PlantFmu);
pub use fmi2_c_abi as c_abi;
