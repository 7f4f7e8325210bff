//! The FMI 2.0 front-end: its C types, C functions ([`export_fmi2!`](crate::export_fmi2)),
//! `modelDescription.xml` and `documentation/index.html`.

pub mod abi;
pub mod binding;
pub mod description;
pub mod documentation;
