//! The FMI 3.0 C functions of IPC_Plant (Co-Simulation and Model Exchange): the model
//! (`ipc_plant_model`) behind the export layer's FMI 3.0 front-end. This crate is what the FMI 3.0
//! FMU's shared library is built from; `ipc-plant-fmi2` builds the FMI 2.0 one from the same model.

pub use ipc_plant_model::*;

fmi_export::export_fmi3!(PlantFmu);
pub use fmi3_c_abi as c_abi;
