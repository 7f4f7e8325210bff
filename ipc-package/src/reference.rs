//! `docs/fmu-reference.md`: every variable of every FMU of [`FMUS`](crate::FMUS) as Markdown
//! tables, rendered from the same declarations as `modelDescription.xml`, so the page cannot
//! drift from the FMUs. `tests/fmu_reference.rs` fails when the committed page differs from
//! this rendering and prints the command that rewrites it.

use crate::FmuSpec;
use fmi_export::variables::{Kind, ModelInfo, Start, Variable};

/// The command that rewrites the page, printed by the staleness test and named in the page.
pub const REGENERATE: &str = "IPC_WRITE_FMU_REFERENCE=1 cargo test -p ipc-package --test fmu_reference";

/// Path of the page, relative to the repository root.
pub const PAGE: &str = "docs/fmu-reference.md";

/// A cell of a Markdown table: pipes escaped and line breaks joined, so a description cannot
/// break the row.
fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace('\n', " ")
}

/// A number as the model description writes it (Rust's shortest round-trip form).
fn number(x: f64) -> String {
    format!("{x}")
}

fn start_text(v: &Variable, info: &ModelInfo) -> String {
    match (v.start, v.kind) {
        (Some(Start::Integer(x)), Kind::Enumeration(t)) => {
            let item = info.enum_item(t, x).map(|i| i.name);
            match item {
                Some(name) => format!("`{name}` ({x})"),
                None => format!("{x} (no item of {t})"),
            }
        }
        (Some(Start::Real(x)), _) => number(x),
        (Some(Start::Integer(x)), _) => x.to_string(),
        (Some(Start::Boolean(x)), _) => x.to_string(),
        (Some(Start::String(s)), _) => format!("`\"{s}\"`"),
        (None, _) => String::new(),
    }
}

fn type_text(kind: Kind) -> String {
    match kind {
        Kind::Enumeration(t) => format!("Enumeration `{t}`"),
        k => k.access_type().to_string(),
    }
}

/// One FMU's section: its variables in declaration order (= value-reference order), then its
/// enumeration types with their items.
fn fmu_section(info: &ModelInfo) -> String {
    let mut s = format!("## {}\n\n{}\n\n", info.model_name, cell(info.description));
    s.push_str(&format!(
        "Model identifier `{}`; {} variables.\n\n",
        info.model_identifier,
        info.variables.len()
    ));
    s.push_str("| name | causality | variability | type | unit | start | min | max | description |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for v in info.variables {
        let variability = format!("{:?}", v.variability).to_lowercase();
        s.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            v.name,
            v.causality.name(),
            variability,
            type_text(v.kind),
            v.unit.unwrap_or(""),
            start_text(v, info),
            v.min.map(number).unwrap_or_default(),
            v.max.map(number).unwrap_or_default(),
            cell(v.description),
        ));
    }
    for e in info.enumerations {
        s.push_str(&format!("\nEnumeration `{}`: {}\n\n", e.name, cell(e.description)));
        for i in e.items {
            s.push_str(&format!("- `{}` = {}: {}\n", i.name, i.value, cell(i.description)));
        }
    }
    s
}

/// The whole page for the given FMUs.
pub fn markdown(fmus: &[FmuSpec]) -> String {
    let mut s = String::from("# FMU reference\n\n");
    s.push_str(&format!(
        "Generated from the variable declarations (`declare_variables!` in `ipc-plant-model` and \
         `ipc-controller-model`), the same source as each FMU's `modelDescription.xml`; do not edit \
         by hand. After changing a declaration, rewrite it with\n`{REGENERATE}`.\n\n"
    ));
    s.push_str(
        "FMI 2.0, co-simulation and model exchange. Units are SI as declared; `min` and `max` are FMI's inclusive \
         bounds, and a value that must be strictly positive declares none (its description says \
         \"must be > 0\", checked at `fmi2ExitInitializationMode`). Each FMU's \
         `documentation/index.html` carries the same table with the value references.\n\n",
    );
    let names: Vec<String> = fmus.iter().map(|f| format!("[{0}](#{1})", f.info.model_name, f.info.model_name.to_lowercase())).collect();
    s.push_str(&format!("Contents: {}.\n", names.join(", ")));
    for f in fmus {
        s.push('\n');
        s.push_str(&fmu_section(f.info));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pipe_in_a_description_cannot_break_the_row() {
        assert_eq!(cell("a | b\nc"), "a \\| b c");
    }

    #[test]
    fn every_declared_variable_has_one_row() {
        let page = markdown(crate::FMUS);
        for f in crate::FMUS {
            for v in f.info.variables {
                let rows = page.lines().filter(|l| l.starts_with(&format!("| `{}` |", v.name))).count();
                // a name may occur in both FMUs (x, F, cart_mass, ...)
                let fmus_with_it = crate::FMUS.iter().filter(|g| g.info.by_name(v.name).is_some()).count();
                assert_eq!(rows, fmus_with_it, "{} of {}", v.name, f.info.model_name);
            }
        }
    }
}
