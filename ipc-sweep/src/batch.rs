//! `ipc sweep-batch`: the worker side of a sweep. Reads runs as JSON lines (the lines of a sweep's
//! runs.jsonl), runs each closed loop through IPC_Plant.fmu and IPC_Controller.fmu with
//! `ipc_sim::LoopFmus` (the FMUs are loaded once per batch, instantiated per run), and writes one
//! JSON line of metrics per run, in input order.
//!
//! Input line: `{"id": 7, "algorithm": 1, "stop_time": 10.0, "step": 0.001, "x_limit": null,
//! "set": [["plant", "pendulum_length", "real", 0.5], ["plant", "friction_model", "integer", 1],
//! ["plant", "end_stops", "boolean", true]]}`
//! (other keys are ignored). A run that the FMUs reject, or whose state stops being finite, is
//! reported with outcome "error" and the message; the batch goes on.

use ipc_sim::cases::{Case, Component, Value};
use ipc_sim::master::MasterError;
use ipc_sim::{metrics, LoopFmus, Trace};
use serde_json::{json, Value as Json};
use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::path::Path;

/// Why a batch stopped (a run the FMUs reject does not stop it: it is an "error" outcome).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    #[error("cannot open {}: {source}", path.display())]
    Open { path: std::path::PathBuf, source: std::io::Error },
    #[error("cannot load the FMUs from {}: {source}", dir.display())]
    Load { dir: std::path::PathBuf, source: MasterError },
    #[error("reading the input: {0}")]
    Input(std::io::Error),
    #[error("input line {line}: {source}")]
    Line { line: usize, source: LineError },
}

/// What is wrong with one input line.
#[derive(Debug, thiserror::Error)]
pub enum LineError {
    #[error("not a JSON object: {0}")]
    NotJson(#[from] serde_json::Error),
    #[error("missing {0}")]
    Missing(&'static str),
    /// An entry of "set" (the problem says which part).
    #[error("set: {0}")]
    Assignment(String),
}

fn assignment(problem: impl Into<String>) -> LineError {
    LineError::Assignment(problem.into())
}

/// One parsed input line.
pub struct BatchRun {
    pub id: u64,
    pub algorithm: i32,
    pub stop_time: f64,
    pub step: f64,
    pub x_limit: Option<f64>,
    pub parameters: Vec<(Component, &'static str, Value)>,
    /// Boolean parameters (type "boolean" in the input line).
    pub flags: Vec<(Component, &'static str, bool)>,
}

/// Variable names live as long as the process (ipc_sim's Case holds `&'static str`); there are
/// only as many as the two FMUs declare.
#[derive(Default)]
pub struct Names(HashMap<String, &'static str>);

impl Names {
    fn get(&mut self, s: &str) -> &'static str {
        if let Some(n) = self.0.get(s) {
            return n;
        }
        let leaked: &'static str = Box::leak(s.to_string().into_boxed_str());
        self.0.insert(s.to_string(), leaked);
        leaked
    }
}

pub fn parse_line(line: &str, names: &mut Names) -> Result<BatchRun, LineError> {
    let v: Json = serde_json::from_str(line)?;
    let num = |k: &str, what: &'static str| v.get(k).and_then(Json::as_f64).ok_or(LineError::Missing(what));
    let id = v.get("id").and_then(Json::as_u64).ok_or(LineError::Missing("run id"))?;
    let algorithm = v.get("algorithm").and_then(Json::as_i64).ok_or(LineError::Missing("algorithm"))? as i32;
    let x_limit = v.get("x_limit").and_then(Json::as_f64);
    let mut parameters = Vec::new();
    let mut flags = Vec::new();
    for a in v.get("set").and_then(Json::as_array).ok_or(LineError::Missing("set"))? {
        let a = a
            .as_array()
            .filter(|a| a.len() == 4)
            .ok_or_else(|| assignment("expected [component, name, type, value]"))?;
        let component = match a[0].as_str() {
            Some("plant") => Component::Plant,
            Some("controller") => Component::Controller,
            _ => return Err(assignment(format!("unknown component {}", a[0]))),
        };
        let name = names.get(a[1].as_str().ok_or_else(|| assignment("name is not a string"))?);
        if a[2].as_str() == Some("boolean") {
            flags.push((
                component,
                name,
                a[3].as_bool().ok_or_else(|| assignment("boolean value is not true or false"))?,
            ));
            continue;
        }
        let value = match a[2].as_str() {
            Some("real") => Value::Real(a[3].as_f64().ok_or_else(|| assignment("real value is not a number"))?),
            Some("integer") => {
                Value::Integer(a[3].as_i64().ok_or_else(|| assignment("integer value is not an integer"))? as i32)
            }
            _ => return Err(assignment(format!("unknown type {}", a[2]))),
        };
        parameters.push((component, name, value));
    }
    let (stop_time, step) = (num("stop_time", "number stop_time")?, num("step", "number step")?);
    Ok(BatchRun { id, algorithm, stop_time, step, x_limit, parameters, flags })
}

fn finite_or_null(x: f64) -> Json {
    if x.is_finite() {
        json!(x)
    } else {
        Json::Null
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| if x.abs() > m { x.abs() } else { m })
}

/// The result line of a run.
pub fn result(run: &BatchRun, trace: Result<Trace, MasterError>) -> Json {
    // The "error" column holds the message: the results are a table, not a program's input.
    let trace = trace.map_err(|e| e.to_string()).and_then(|t| {
        match t.x.iter().zip(&t.theta).position(|(x, th)| !x.is_finite() || !th.is_finite()) {
            Some(k) => Err(format!("the state is not finite from t = {} s on", t.t[k])),
            None => Ok(t),
        }
    });
    match trace {
        Err(e) => json!({
            "id": run.id, "outcome": "error", "stayed_up": Json::Null, "settled": Json::Null,
            "settling_time": Json::Null, "iae_x": Json::Null, "iae_theta": Json::Null, "peak_force": Json::Null,
            "effort": Json::Null, "chatter": Json::Null, "max_abs_x": Json::Null, "max_abs_theta": Json::Null,
            "late_x": Json::Null, "late_theta": Json::Null, "saturated_points": Json::Null, "error": e,
        }),
        Ok(t) => {
            let m = metrics(&t);
            let max_x = max_abs(&t.x);
            let settled = m.settling_time.is_some();
            let outcome = if !m.stayed_up {
                "fell"
            } else if run.x_limit.is_some_and(|l| max_x > l) {
                "off_rail"
            } else if settled {
                "settled"
            } else {
                "up"
            };
            json!({
                "id": run.id, "outcome": outcome, "stayed_up": m.stayed_up, "settled": settled,
                "settling_time": m.settling_time.map_or(Json::Null, finite_or_null),
                "iae_x": finite_or_null(m.iae_x), "iae_theta": finite_or_null(m.iae_theta),
                "peak_force": finite_or_null(m.peak_force), "effort": finite_or_null(m.effort),
                "chatter": finite_or_null(m.chatter), "max_abs_x": finite_or_null(max_x),
                "max_abs_theta": finite_or_null(max_abs(&t.theta)), "late_x": finite_or_null(m.late_x),
                "late_theta": finite_or_null(m.late_theta), "saturated_points": m.saturated_points,
                "error": Json::Null,
            })
        }
    }
}

pub fn simulate(fmus: &LoopFmus, run: &BatchRun) -> Result<Trace, MasterError> {
    let case = Case {
        id: "sweep",
        title: "sweep run",
        parameters: run.parameters.clone(),
        stop_time: run.stop_time,
        step: run.step,
    };
    fmus.run_with_flags(&case, run.algorithm, &run.flags)
}

/// Run the batch of runs in `input` (JSON lines; standard input when `None`) through the FMUs in
/// `fmu_dir`, writing one JSON line of metrics per run to standard output.
pub fn run(fmu_dir: &Path, input: Option<&Path>) -> Result<(), BatchError> {
    let reader: Box<dyn BufRead> = match input {
        Some(p) => Box::new(std::io::BufReader::new(
            std::fs::File::open(p).map_err(|source| BatchError::Open { path: p.to_path_buf(), source })?,
        )),
        None => Box::new(std::io::stdin().lock()),
    };
    let fmus = LoopFmus::load(fmu_dir).map_err(|source| BatchError::Load { dir: fmu_dir.to_path_buf(), source })?;
    let mut names = Names::default();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for (n, line) in reader.lines().enumerate() {
        let line = line.map_err(BatchError::Input)?;
        if line.trim().is_empty() {
            continue;
        }
        let run = parse_line(&line, &mut names).map_err(|source| BatchError::Line { line: n + 1, source })?;
        let r = result(&run, simulate(&fmus, &run));
        // A closed pipe (the driver or worker went away) ends the batch quietly.
        if writeln!(out, "{r}").is_err() {
            std::process::exit(3);
        }
    }
    if out.flush().is_err() {
        std::process::exit(3);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_run_line() {
        let mut names = Names::default();
        let r = parse_line(
            r#"{"id":7,"point":3,"algorithm":2,"stop_time":10.0,"step":0.001,"x_limit":null,
               "set":[["plant","pendulum_length","real",0.5],["plant","friction_model","integer",1],
                      ["plant","end_stops","boolean",true]]}"#,
            &mut names,
        )
        .unwrap();
        assert_eq!((r.id, r.algorithm, r.stop_time, r.step, r.x_limit), (7, 2, 10.0, 0.001, None));
        assert_eq!(r.parameters[0], (Component::Plant, "pendulum_length", Value::Real(0.5)));
        assert_eq!(r.parameters[1], (Component::Plant, "friction_model", Value::Integer(1)));
        assert_eq!(r.flags, vec![(Component::Plant, "end_stops", true)]);
        assert!(matches!(parse_line(r#"{"id":1}"#, &mut names), Err(LineError::Missing("algorithm"))));
        let bad = r#"{"id":1,"algorithm":1,"stop_time":1.0,"step":0.5,"set":[["plant","end_stops","boolean",1]]}"#;
        let e = parse_line(bad, &mut names).err().unwrap();
        assert_eq!(e.to_string(), "set: boolean value is not true or false");
    }

    #[test]
    fn errors_and_non_finite_states_are_error_outcomes() {
        let run = BatchRun {
            id: 1,
            algorithm: 1,
            stop_time: 1.0,
            step: 0.5,
            x_limit: None,
            parameters: vec![],
            flags: vec![],
        };
        let missing = MasterError::NoVariable { model: "IPC_Plant".into(), name: "q".into() };
        let r = result(&run, Err(missing));
        assert_eq!(r["outcome"], "error");
        assert_eq!(r["error"], "IPC_Plant has no variable q");
        let t = Trace {
            t: vec![0.0, 0.5, 1.0],
            x: vec![0.0, f64::NAN, 0.0],
            x_dot: vec![0.0; 3],
            theta: vec![0.0; 3],
            theta_dot: vec![0.0; 3],
            force: vec![0.0; 3],
            s: vec![0.0; 3],
            psi_hat: vec![0.0; 3],
            status: vec![0; 3],
        };
        let r = result(&run, Ok(t));
        assert_eq!(r["outcome"], "error");
        assert!(r["error"].as_str().unwrap().contains("t = 0.5"));
    }
}
