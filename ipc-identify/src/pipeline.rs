//! `ipc identify` as one library pipeline: read each episode's file and join them, run the
//! input checks, identify, and render the outputs. The command line only parses its arguments,
//! lists the files, calls these and writes what they return; the re-simulation with the plant
//! FMU lives with the native master (`ipc_sim::replay`), which knows FMI and this crate does not.

use crate::checks::{failed_checks, Check, CheckError};
use crate::data::{join, read_record, Record};
use crate::report::{episode_scores, episodes_json, report_html, result_json, start_values, EpisodeScore, FmuCheck};
use crate::{identify_with_progress, Identification, IdentifyError, ModelConfig, Options, Progress, ReadError, ReadOptions};
use std::path::PathBuf;

/// What stops the pipeline, each naming its input.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("cannot read {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// A file that does not read; `usage` when the column options do not fit it (the command
    /// line's mistake rather than the file's).
    #[error("{episode}: {error}")]
    Read { episode: String, error: ReadError, usage: bool },
    #[error(transparent)]
    Join(ReadError),
    /// Every failed input check, all at once.
    #[error("the input looks mis-read (checked before fitting):\n{}", .0.iter().map(|e| format!("- {e}")).collect::<Vec<_>>().join("\n"))]
    Checks(Vec<CheckError>),
    #[error(transparent)]
    Identify(#[from] IdentifyError),
}

/// One episode's file and the name it goes by (its file name, or its path when two share one).
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeFile {
    pub name: String,
    pub path: PathBuf,
}

/// Read every file as an episode of one rig, and join them.
pub fn read_episodes(files: &[EpisodeFile], read: &ReadOptions) -> Result<Record, PipelineError> {
    let mut records = Vec::with_capacity(files.len());
    for f in files {
        let text =
            std::fs::read_to_string(&f.path).map_err(|source| PipelineError::Io { path: f.path.clone(), source })?;
        let record = read_record(&text, &f.name, read).map_err(|error| {
            let usage = match &error {
                ReadError::ColumnNotInHeader { .. } | ReadError::RequiredLeftOut { .. } => true,
                ReadError::MissingColumn { signal, .. } => read.columns.contains_key(*signal),
                _ => false,
            };
            PipelineError::Read { episode: f.name.clone(), error, usage }
        })?;
        records.push(record);
    }
    join(records).map_err(PipelineError::Join)
}

/// The input checks (a lab's usual mistakes), every failure at once.
pub fn check(record: &Record, read: &ReadOptions, skip: &[Check]) -> Result<(), PipelineError> {
    let failed = failed_checks(record, read, skip);
    if failed.is_empty() {
        Ok(())
    } else {
        Err(PipelineError::Checks(failed))
    }
}

/// Identify `record` against `nominal`, calling `progress` before each candidate's fit.
pub fn identify(
    record: &Record,
    nominal: ModelConfig,
    options: &Options,
    progress: &dyn Fn(&Progress),
) -> Result<Identification, PipelineError> {
    Ok(identify_with_progress(record.data.clone(), nominal, options, progress)?)
}

/// What an identification writes besides the FMU parameter set (which the packaging crate
/// renders): result.json, start_values.json and report.html, and the episodes' scores.
pub struct Outputs {
    pub result_json: serde_json::Value,
    pub start_values: serde_json::Value,
    pub report_html: String,
    pub scores: Vec<EpisodeScore>,
}

/// The outputs of `id` on `record`, with the FMU's re-simulation if one ran.
pub fn outputs(id: &Identification, record: &Record, fmu: Option<&FmuCheck>, elapsed: f64) -> Outputs {
    let scores = episode_scores(id);
    let mut result = result_json(id, fmu, elapsed);
    if let (Some(obj), serde_json::Value::Object(input)) =
        (result.as_object_mut(), episodes_json(&scores, &record.notes, id.horizon))
    {
        obj.extend(input);
    }
    Outputs {
        report_html: report_html(id, fmu, elapsed, &scores, &record.notes),
        start_values: start_values(id),
        result_json: result,
        scores,
    }
}
