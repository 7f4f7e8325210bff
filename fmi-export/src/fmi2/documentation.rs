//! `documentation/index.html` of an FMU: the model's own text plus its variable table, generated
//! from the same declarations as the model description.

use crate::description::{escape, guid};
use crate::variables::*;

fn start_text(v: &Variable, info: &ModelInfo) -> String {
    match (v.start, v.kind) {
        (Some(Start::Real(x)), _) => format!("{x}"),
        (Some(Start::Integer(x)), Kind::Enumeration(t)) => {
            let item = info.enum_item(t, x).map_or("?", |i| i.name);
            format!("{x} ({item})")
        }
        (Some(Start::Integer(x)), _) => format!("{x}"),
        (Some(Start::Boolean(x)), _) => format!("{x}"),
        (Some(Start::String(x)), _) => format!("\"{}\"", escape(x)),
        (None, _) => String::new(),
    }
}

fn range_text(v: &Variable) -> String {
    match (v.min, v.max) {
        (None, None) => String::new(),
        (Some(a), None) => format!("&ge; {a}"),
        (None, Some(b)) => format!("&le; {b}"),
        (Some(a), Some(b)) => format!("[{a}, {b}]"),
    }
}

/// Complete HTML page of the FMI 2.0 archive; `body` is the model's own description (HTML fragment).
pub fn documentation_html(info: &ModelInfo, body: &str) -> String {
    let interface = format!(
        "FMI 2.0 co-simulation. Model identifier <code>{}</code>, GUID <code>{}</code>.",
        escape(info.model_identifier),
        guid(info)
    );
    page(info, body, &interface)
}

/// The same page for the FMI 3.0 archive: its token, and the variables FMI 3.0 adds.
pub fn documentation_html_fmi3(info: &'static ModelInfo, body: &str) -> String {
    let mut interface = format!(
        "FMI 3.0 Co-Simulation{}. Model identifier <code>{}</code>, instantiationToken <code>{}</code>. \
         The value references are those of the FMI 2.0 archive; FMI 3.0 adds the independent variable \
         <code>time</code> (value reference {})",
        if info.model_exchange.is_some() { " and Model Exchange" } else { "" },
        escape(info.model_identifier),
        crate::fmi3::description::instantiation_token(info),
        crate::fmi3::time_vr(info),
    );
    let indicators = info.model_exchange.map_or(0, |m| m.event_indicators);
    if indicators > 0 {
        interface.push_str(&format!(
            " and the event indicators <code>{}</code> to <code>{}</code> (value references {} to {})",
            crate::fmi3::event_indicator_name(0),
            crate::fmi3::event_indicator_name(indicators - 1),
            crate::fmi3::event_indicator_vr(info, 0),
            crate::fmi3::event_indicator_vr(info, indicators - 1),
        ));
    }
    interface.push('.');
    page(info, body, &interface)
}

fn page(info: &ModelInfo, body: &str, interface: &str) -> String {
    let mut rows = String::new();
    for (title, filter) in
        [("Inputs", Causality::Input), ("Outputs", Causality::Output), ("Parameters", Causality::Parameter)]
    {
        let vars: Vec<&Variable> = info.variables.iter().filter(|v| v.causality == filter).collect();
        if vars.is_empty() {
            continue;
        }
        rows.push_str(&format!("<tr><th colspan=\"7\" class=\"group\">{title}</th></tr>\n"));
        for v in vars {
            let kind = match v.kind {
                Kind::Enumeration(t) => format!("Enumeration {t}"),
                k => k.access_type().to_string(),
            };
            rows.push_str(&format!(
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{:?}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
                escape(v.name),
                v.vr,
                kind,
                v.variability,
                v.unit.unwrap_or(""),
                start_text(v, info),
                escape(v.description)
                    + &if range_text(v).is_empty() { String::new() } else { format!(" <em>Range {}</em>", range_text(v)) },
            ));
        }
    }
    let mut enums = String::new();
    for e in info.enumerations {
        enums.push_str(&format!("<h3>{}</h3><p>{}</p><ul>", escape(e.name), escape(e.description)));
        for i in e.items {
            enums.push_str(&format!(
                "<li><code>{}</code> = {}: {}</li>",
                escape(i.name),
                i.value,
                escape(i.description)
            ));
        }
        enums.push_str("</ul>");
    }
    format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{name}</title>
<style>
body {{ font-family: sans-serif; max-width: 60em; margin: 2em auto; line-height: 1.45; }}
table {{ border-collapse: collapse; width: 100%; font-size: 90%; }}
td, th {{ border: 1px solid #bbb; padding: 0.25em 0.5em; vertical-align: top; text-align: left; }}
th.group {{ background: #eee; }}
code, pre {{ background: #f6f6f6; }}
</style></head><body>
<h1>{name} {version}</h1>
<p>{description}</p>
<p>{interface}</p>
{body}
<h2>Variables</h2>
<p>Value references are fixed by the declaration order; all units are SI.</p>
<table><tr><th>Name</th><th>VR</th><th>Type</th><th>Variability</th><th>Unit</th><th>Start</th><th>Description</th></tr>
{rows}</table>
{enums_heading}{enums}
<h2>Default experiment</h2>
<p>Start {start} s, stop {stop} s, communication step {step} s.</p>
</body></html>
"#,
        name = escape(info.model_name),
        version = escape(info.version),
        description = escape(info.description),
        interface = interface,
        body = body,
        rows = rows,
        enums_heading = if info.enumerations.is_empty() { "" } else { "<h2>Enumerations</h2>" },
        enums = enums,
        start = info.default_experiment.start_time,
        stop = info.default_experiment.stop_time,
        step = info.default_experiment.step_size,
    )
}
