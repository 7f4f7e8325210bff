//! What the reports of `ipc demo` and `ipc identify` share: a small document model rendered as
//! Markdown and HTML ([`doc`]: headings, text, tables, figures, notes, collapsible parts; the one
//! place that escapes), SVG plots ([`plot`]), number formats for people ([`format`]) and writing
//! a set of files so that a failure leaves none half-written ([`files`]).
//! Nothing here knows the pendulum: the domain text is written by the crates that own it.

pub mod doc;
pub mod files;
pub mod format;
pub mod plot;

pub use doc::{Align, Cell, Doc, Table};
pub use files::{write_files, WriteError};
pub use plot::{PlotError, Svg};
