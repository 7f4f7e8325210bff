//! What `documentation/` of an FMU tells a user who has only the .fmu: besides the model's own
//! text and the variable table (`fmi_export::documentation`), how to wire the closed loop, the
//! paper's cases as parameter values, the recommended communication step, the platforms the
//! archive has binaries for and, in the controller, the rig protocol as `protocol.html`.
//! Everything but the prose is generated from the declarations (`ModelInfo`) and the case table
//! of `ipc_sim::cases`, the same sources as the model description and the SSP.

use crate::{FmiVersion, FmuSpec};
use fmi_export::description::escape;
use fmi_export::variables::{Kind, ModelInfo};
use ipc_sim::cases::{extra_cases, paper_cases, Case, Component, Value, ALGORITHMS, CONNECTIONS};
use std::fmt::Write as _;

/// The rig protocol (docs/protocol.md), shipped as `documentation/protocol.html` of the
/// controller FMU, which implements its controller side.
pub const PROTOCOL_MARKDOWN: &str = include_str!("../../docs/protocol.md");
pub const PROTOCOL_PAGE: &str = "protocol.html";

fn info(c: Component) -> &'static ModelInfo {
    match c {
        Component::Plant => &ipc_plant_model::INFO,
        Component::Controller => &ipc_controller_model::INFO,
    }
}

fn component_of(spec: &FmuSpec) -> Option<Component> {
    [Component::Plant, Component::Controller]
        .into_iter()
        .find(|c| info(*c).model_identifier == spec.info.model_identifier)
}

/// `component.variable = value unit`, an enumeration by item name, an angle also in degrees.
fn value_text(c: Component, name: &str, value: Value) -> String {
    let var = info(c).variables.iter().find(|v| v.name == name);
    let unit = var.and_then(|v| v.unit).unwrap_or("");
    let v = match (var.map(|v| v.kind), value) {
        (Some(Kind::Enumeration(t)), Value::Integer(i)) => {
            let item = info(c).enum_item(t, i).map_or("?", |it| it.name);
            format!("{i} ({item})")
        }
        (_, Value::Real(x)) if unit == "rad" => format!("{x} rad ({:.4} deg)", x.to_degrees()),
        (_, Value::Real(x)) => format!("{x} {unit}"),
        (_, Value::Integer(i)) => format!("{i}"),
    };
    format!("<code>{}.{}</code> = {}", c.instance_name(), escape(name), escape(v.trim_end()))
}

fn case_rows(cases: &[Case]) -> String {
    let mut rows = String::new();
    for case in cases {
        let values: Vec<String> = case.parameters.iter().map(|(c, n, v)| value_text(*c, n, *v)).collect();
        let _ = writeln!(
            rows,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{} s, step {} s</td></tr>",
            escape(case.id),
            escape(case.title),
            values.join("<br>"),
            case.stop_time,
            case.step
        );
    }
    rows
}

/// The page section on the closed loop: wiring, cases, communication step, platforms.
pub fn closed_loop_section(spec: &FmuSpec, platforms: &[(String, String)]) -> String {
    let mut w = String::new();
    w.push_str("<h2 id=\"wiring\">Closed loop: how to wire the two FMUs</h2>\n");
    w.push_str(
        "<p>The loop is <code>IPC_Plant</code> (cart and pendulum) and <code>IPC_Controller</code> (SMC or \
         AFSMC). The controller reads the plant's <b>measured</b> positions <code>x_meas</code> and \
         <code>theta_meas</code> (sensor noise and encoder quantisation act only there) and its true \
         velocities:</p>\n<table><tr><th>from</th><th>to</th></tr>\n",
    );
    for (from, out, to, inp) in CONNECTIONS {
        let _ = writeln!(
            w,
            "<tr><td><code>{}.{}</code></td><td><code>{}.{}</code></td></tr>",
            from.instance_name(),
            escape(out),
            to.instance_name(),
            escape(inp)
        );
    }
    w.push_str(
        "</table>\n<p class=\"warning\"><b>Do not wire <code>plant.x</code> to <code>controller.x</code> or \
         <code>plant.theta</code> to <code>controller.theta</code>.</b> The loop still runs, but the controller \
         then sees the true state, which silently removes the paper's position-noise case (and any \
         quantisation). <code>IPC_ClosedLoop.ssp</code>, written next to the FMUs by <code>ipc bundle</code>, \
         has this wiring and one parameter set per case.</p>\n",
    );

    w.push_str("<h2 id=\"cases\">The paper's cases</h2>\n");
    w.push_str(
        "<p>All cases start from the paper's initial state <code>plant.x0</code> = 0.7 m, \
         <code>plant.theta0</code> = 8 deg (0.13963 rad, set in radians), velocities 0, and run 10 s. \
         The FMUs' own start values are the rest state (<code>theta0</code> = 0): set these values before \
         <code>fmi2EnterInitializationMode</code>. Each case is run with <code>controller.algorithm</code> = ",
    );
    let algs: Vec<String> = ALGORITHMS.iter().map(|(n, v)| format!("{v} ({})", escape(n))).collect();
    let _ = write!(w, "{}", algs.join(" or "));
    w.push_str(". Parameters a case sets (everything else keeps its start value):</p>\n");
    w.push_str("<table><tr><th>case</th><th>what</th><th>parameters</th><th>run</th></tr>\n");
    w.push_str(&case_rows(&paper_cases()));
    w.push_str("<tr><th colspan=\"4\" class=\"group\">Further scenarios</th></tr>\n");
    w.push_str(&case_rows(&extra_cases()));
    w.push_str("</table>\n");

    let step = spec.info.default_experiment.step_size;
    w.push_str("<h2 id=\"step\">Recommended communication step</h2>\n");
    let _ = writeln!(
        w,
        "<p><b>{step} s</b> (the default experiment; the paper's cases use it). The controller's force is held \
         constant over a communication step (zero-order hold), so the step is part of the closed loop: a larger \
         step is a slower controller, not a coarser approximation. The plant integrates adaptively to each \
         communication point (<code>integrator_tolerance</code>), so its own accuracy does not depend on the \
         step. A master that exchanges signals Jacobi-style (fmpy's SSP master, libcosim) adds one step of \
         delay; halving the step halves that difference.</p>"
    );

    w.push_str("<h2 id=\"platforms\">Platforms</h2>\n<p>This archive has binaries for:</p>\n<ul>\n");
    for (folder, note) in platforms {
        let _ = writeln!(w, "<li><code>binaries/{}/</code>: {}</li>", escape(folder), escape(note));
    }
    match spec.version {
        FmiVersion::V2 => w.push_str(
            "</ul>\n<p>FMI 2.0 co-simulation, 64-bit. A master on another platform cannot load this FMU unless a \
             binary for it was merged in (<code>ipc bundle --extra-binaries DIR</code>, see the project README).</p>\n",
        ),
        FmiVersion::V3 => w.push_str(
            "</ul>\n<p>FMI 3.0 Co-Simulation and Model Exchange, 64-bit. Binaries built elsewhere are merged into the \
             FMI 2.0 archives only (<code>ipc bundle --extra-binaries DIR</code>); this archive has the ones listed.</p>\n",
        ),
    }

    if component_of(spec) == Some(Component::Controller) {
        let _ = writeln!(
            w,
            "<h2 id=\"hardware\">Hardware</h2>\n<p>With <code>io_backend</code> set to a UDP or serial address the \
             controller drives a real rig instead of the FMI inputs; the wire protocol is in \
             <a href=\"{PROTOCOL_PAGE}\">{PROTOCOL_PAGE}</a> (in this archive's <code>documentation/</code>).</p>"
        );
    }
    w
}

/// The rig protocol as a complete HTML page.
pub fn protocol_html() -> String {
    let mut options = pulldown_cmark::Options::empty();
    options.insert(pulldown_cmark::Options::ENABLE_TABLES);
    let parser = pulldown_cmark::Parser::new_ext(PROTOCOL_MARKDOWN, options);
    let mut body = String::new();
    pulldown_cmark::html::push_html(&mut body, parser);
    format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>IPC rig protocol</title>
<style>
body {{ font-family: sans-serif; max-width: 60em; margin: 2em auto; line-height: 1.45; }}
table {{ border-collapse: collapse; font-size: 90%; }}
td, th {{ border: 1px solid #bbb; padding: 0.25em 0.5em; vertical-align: top; text-align: left; }}
code, pre {{ background: #f6f6f6; }}
</style></head><body>
<p><a href="index.html">IPC_Controller</a></p>
{body}</body></html>
"#
    )
}

/// Files of `documentation/`: (name inside the folder, content). `index.html` is first.
pub fn pages(spec: &FmuSpec, platforms: &[(String, String)]) -> Vec<(String, String)> {
    // The wiring and the cases first: what a user needs before the model's own description.
    let body = format!("{}\n{}", closed_loop_section(spec, platforms), spec.documentation);
    let index = match spec.version {
        FmiVersion::V2 => fmi_export::documentation::documentation_html(spec.info, &body),
        FmiVersion::V3 => fmi_export::documentation::documentation_html_fmi3(spec.info, &body),
    };
    let mut pages = vec![("index.html".to_string(), index)];
    if component_of(spec) == Some(Component::Controller) {
        pages.push((PROTOCOL_PAGE.to_string(), protocol_html()));
    }
    pages
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FMUS;

    #[test]
    fn the_page_names_the_measured_inputs_and_the_paper_start_values() {
        let platforms = vec![("linux64".to_string(), "x86-64 Linux".to_string())];
        for spec in FMUS {
            let pages = pages(spec, &platforms);
            let index = &pages[0].1;
            assert!(index.contains("<code>plant.x_meas</code></td><td><code>controller.x</code>"), "{index}");
            assert!(index.contains("<code>plant.theta_meas</code></td><td><code>controller.theta</code>"));
            // x0 = 0.7 m and theta0 = 8 deg come from the case table, not from the prose.
            assert!(
                index.contains(
                    "<code>plant.x0</code> = 0.7 m<br><code>plant.theta0</code> = 0.13962634015954636 rad (8.0000 deg)"
                ),
                "{index}"
            );
            assert!(index.contains("<code>plant.friction_model</code> = 1 (paper)"), "{index}");
            assert!(index.contains("<code>binaries/linux64/</code>: x86-64 Linux"));
            let is_controller = spec.package == "ipc-controller-fmi2";
            assert_eq!(pages.len(), if is_controller { 2 } else { 1 });
            assert_eq!(index.contains("href=\"protocol.html\""), is_controller);
        }
    }

    #[test]
    fn the_protocol_page_renders_the_markdown_tables() {
        let html = protocol_html();
        assert!(html.contains("<h1>IPC rig protocol, versions 1 and 2</h1>"), "{html}");
        assert!(html.contains("<table>") && html.contains("<td>sample_after_us</td>"), "{html}");
        assert!(!html.contains("|---"), "a table was left as markdown");
    }
}
