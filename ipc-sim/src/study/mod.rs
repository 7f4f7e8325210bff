//! The paper's simulation study through the FMUs (`ipc demo`): every case of [`paper_cases`] and
//! [`extra_cases`] with each controller of [`ALGORITHMS`], the AFSMC fuzzy-set design sweep
//! (afsmc_s_scale x afsmc_width) on the paper cases, and AFSMC re-runs over a long horizon; then
//! the verdicts on the paper's claims computed from the metrics ([`claims`]) and the report
//! ([`report`]).

pub mod claims;
pub mod report;

use crate::cases::{Component, Value};
use crate::{extra_cases, metrics, paper_cases, Case, LoopFmus, Metrics, Trace, ALGORITHMS};

/// One closed-loop run of a case with a controller.
pub struct Run {
    pub case: Case,
    pub controller: &'static str,
    pub trace: Trace,
    pub metrics: Metrics,
}

/// One AFSMC run of the design sweep.
pub struct SensRun {
    pub case_id: &'static str,
    pub s_scale: f64,
    pub width: f64,
    pub metrics: Metrics,
}

/// The fuzzy-set design sweep (defaults 10 and 1).
pub const S_SCALES: [f64; 3] = [1.0, 10.0, 100.0];
pub const WIDTHS: [f64; 3] = [0.5, 1.0, 2.0];
pub const DEFAULT_DESIGN: (f64, f64) = (10.0, 1.0);
/// Horizon of the AFSMC re-runs that tell a converged Psi_hat from a slowly drifting one [s].
pub const LONG_HORIZON: f64 = 60.0;

/// Every run of the study.
pub struct Study {
    pub runs: Vec<Run>,
    pub sensitivity: Vec<SensRun>,
    pub long_runs: Vec<Run>,
    pub paper_ids: Vec<&'static str>,
}

/// A run of the study that could not be completed.
#[derive(Debug, thiserror::Error)]
#[error("case {case} with {controller}: {message}")]
pub struct StudyError {
    pub case: &'static str,
    pub controller: String,
    pub message: String,
}

/// Run the whole study through `fmus`.
pub fn run_study(fmus: &LoopFmus) -> Result<Study, StudyError> {
    let paper = paper_cases();
    let paper_ids: Vec<&'static str> = paper.iter().map(|c| c.id).collect();
    let mut runs = Vec::new();
    for case in paper.iter().chain(extra_cases().iter()) {
        for (controller, algorithm) in ALGORITHMS {
            let trace = simulate(&fmus, case, algorithm, controller)?;
            let metrics = metrics(&trace);
            runs.push(Run { case: case.clone(), controller, trace, metrics });
        }
    }
    let afsmc = ALGORITHMS.iter().find(|(n, _)| *n == "AFSMC").map(|(_, a)| *a).ok_or_else(|| StudyError {
        case: "all",
        controller: "AFSMC".into(),
        message: "ipc_sim::ALGORITHMS has no AFSMC entry".into(),
    })?;
    let mut sens = Vec::new();
    for case in &paper {
        for &s_scale in &S_SCALES {
            for &width in &WIDTHS {
                let mut c = case.clone();
                c.parameters.push((Component::Controller, "afsmc_s_scale", Value::Real(s_scale)));
                c.parameters.push((Component::Controller, "afsmc_width", Value::Real(width)));
                let label = format!("AFSMC (s_scale {s_scale}, width {width})");
                let trace = simulate(&fmus, &c, afsmc, &label)?;
                sens.push(SensRun { case_id: case.id, s_scale, width, metrics: metrics(&trace) });
            }
        }
    }
    let mut long_runs = Vec::new();
    for case in &paper {
        let mut c = case.clone();
        c.stop_time = LONG_HORIZON;
        let trace = simulate(&fmus, &c, afsmc, &format!("AFSMC ({LONG_HORIZON} s horizon)"))?;
        let metrics = metrics(&trace);
        long_runs.push(Run { case: c, controller: "AFSMC", trace, metrics });
    }
    Ok(Study { runs, sensitivity: sens, long_runs, paper_ids })
}

fn simulate(fmus: &LoopFmus, case: &Case, algorithm: i32, controller: &str) -> Result<Trace, StudyError> {
    let fail = |message: String| StudyError { case: case.id, controller: controller.to_string(), message };
    let trace = fmus.run(case, algorithm).map_err(|e| fail(e.to_string()))?;
    let n = trace.t.len();
    if n < 2 || [&trace.x, &trace.theta, &trace.force, &trace.psi_hat].iter().any(|v| v.len() != n) {
        return Err(fail("the co-simulation returned a malformed trace".into()));
    }
    Ok(trace)
}
