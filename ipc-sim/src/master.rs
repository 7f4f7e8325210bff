//! A native FMI 2.0 co-simulation master for the closed loop, on the `fmi` crate's importer
//! (rust-fmi): it unpacks the .fmu files, loads their libraries and calls them through the C ABI,
//! exactly as any other master would.

use crate::cases::Value;
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::Instance;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::fmi2::Fmi2Error;
use fmi::traits::FmiImport;
use fmi::CS;
use std::path::{Path, PathBuf};

/// What went wrong between the master and an FMU: loading it, finding a variable, or an FMI call
/// that returned an error status (the FMU's own message is in its log).
#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error("cannot import {}: {source}", path.display())]
    Load { path: PathBuf, source: fmi::Error },
    #[error("{model} has no variable {name}")]
    NoVariable { model: String, name: String },
    #[error("fmi2Instantiate {instance}: {source}")]
    Instantiate { instance: String, source: fmi::Error },
    #[error("{instance}: {call} failed: {source}")]
    Call { instance: String, call: &'static str, source: Fmi2Error },
}

/// A loaded FMU (unpacked into a temporary directory that lives as long as this value).
pub struct Fmu {
    import: Fmi2Import,
}

impl Fmu {
    pub fn load(path: &Path) -> Result<Fmu, MasterError> {
        let import: Fmi2Import =
            fmi::import::from_path(path).map_err(|source| MasterError::Load { path: path.to_path_buf(), source })?;
        Ok(Fmu { import })
    }

    /// Value reference of a variable, by name.
    pub fn vr(&self, name: &str) -> Result<u32, MasterError> {
        self.import.model_description().model_variable_by_name(name).map(|v| v.value_reference).map_err(|_| {
            MasterError::NoVariable {
                model: self.import.model_description().model_name.clone(),
                name: name.to_string(),
            }
        })
    }

    /// The importer, for what this master does not wrap (the model description's variables).
    pub fn import(&self) -> &Fmi2Import {
        &self.import
    }

    pub fn instantiate(&self, name: &str) -> Result<Slave, MasterError> {
        let instance = self
            .import
            .instantiate_cs(name, false, false)
            .map_err(|source| MasterError::Instantiate { instance: name.to_string(), source })?;
        Ok(Slave { instance, name: name.to_string() })
    }
}

/// One co-simulation slave.
pub struct Slave {
    instance: Instance<CS>,
    name: String,
}

fn check<T>(r: Result<T, Fmi2Error>, call: &'static str, name: &str) -> Result<T, MasterError> {
    r.map_err(|source| MasterError::Call { instance: name.to_string(), call, source })
}

impl Slave {
    pub fn setup(&mut self, start: f64, stop: f64) -> Result<(), MasterError> {
        check(self.instance.setup_experiment(None, start, Some(stop)), "fmi2SetupExperiment", &self.name)?;
        Ok(())
    }
    pub fn set(&mut self, vr: u32, value: Value) -> Result<(), MasterError> {
        match value {
            Value::Real(x) => check(self.instance.set_real(&[vr], &[x]), "fmi2SetReal", &self.name)?,
            Value::Integer(i) => check(self.instance.set_integer(&[vr], &[i]), "fmi2SetInteger", &self.name)?,
        };
        Ok(())
    }
    pub fn set_boolean(&mut self, vr: u32, value: bool) -> Result<(), MasterError> {
        check(self.instance.set_boolean(&[vr], &[value as i32]), "fmi2SetBoolean", &self.name)?;
        Ok(())
    }
    #[inline]
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), MasterError> {
        check(self.instance.set_real(vrs, values), "fmi2SetReal", &self.name)?;
        Ok(())
    }
    #[inline]
    pub fn get_reals(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<(), MasterError> {
        check(self.instance.get_real(vrs, values), "fmi2GetReal", &self.name)?;
        Ok(())
    }
    pub fn get_integer(&mut self, vr: u32) -> Result<i32, MasterError> {
        let mut v = [0];
        check(self.instance.get_integer(&[vr], &mut v), "fmi2GetInteger", &self.name)?;
        Ok(v[0])
    }
    pub fn enter_initialization(&mut self) -> Result<(), MasterError> {
        check(self.instance.enter_initialization_mode(), "fmi2EnterInitializationMode", &self.name)?;
        Ok(())
    }
    pub fn exit_initialization(&mut self) -> Result<(), MasterError> {
        check(self.instance.exit_initialization_mode(), "fmi2ExitInitializationMode", &self.name)?;
        Ok(())
    }
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), MasterError> {
        check(self.instance.do_step(t, h, true), "fmi2DoStep", &self.name)?;
        Ok(())
    }
    /// fmi2Reset: back to the state right after fmi2Instantiate, for the next run.
    pub fn reset(&mut self) -> Result<(), MasterError> {
        check(self.instance.reset(), "fmi2Reset", &self.name)?;
        Ok(())
    }
    pub fn terminate(&mut self) -> Result<(), MasterError> {
        check(self.instance.terminate(), "fmi2Terminate", &self.name)?;
        Ok(())
    }
}
