//! The FMI 3.0 front-end: its C types, C functions ([`export_fmi3!`](crate::export_fmi3)) and
//! `modelDescription.xml`, over the same core and declarations as FMI 2.0.
//!
//! Beyond the declared variables an FMI 3.0 description has the independent variable `time`
//! and one variable per event indicator; their value references follow the declared ones
//! ([`time_vr`], [`event_indicator_vr`]), so that every FMI 2.0 value reference is the same.

pub mod abi;
pub mod binding;
pub mod description;
pub mod names;

use crate::variables::ModelInfo;

/// Value reference of the independent variable `time`: the first one after the declarations.
pub fn time_vr(info: &ModelInfo) -> u32 {
    info.variables.len() as u32
}

/// Value reference of event indicator `i` (0-based), after `time`.
pub fn event_indicator_vr(info: &ModelInfo, i: usize) -> u32 {
    time_vr(info) + 1 + i as u32
}

/// Name of event indicator `i` (0-based) in the FMI 3.0 description.
pub fn event_indicator_name(i: usize) -> String {
    format!("event_indicator_{}", i + 1)
}
