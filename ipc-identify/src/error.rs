//! The errors of the identification. Each names what was wrong (row, column, signal,
//! parameter) and, where there is one, the fix.

use thiserror::Error;

/// A measured-data file that cannot be used. Rows are the file's line numbers (1-based, the
/// header and any comment lines counted), as an editor or a spreadsheet shows them.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ReadError {
    #[error(
        "unknown signal '{signal}' in a column or scale option (known: {}; --column also takes {})",
        crate::data::SIGNALS.join(", "),
        crate::data::EPISODE
    )]
    UnknownSignal { signal: String },
    #[error("the CSV file is empty: no header line")]
    Empty,
    #[error(
        "required column '{column}' (for {signal}) is missing; the header has: {}; name the column that holds \
         it (--column {signal}=NAME)",
        .header.join(", ")
    )]
    MissingColumn { signal: &'static str, column: String, header: Vec<String> },
    #[error("column '{column}' given for {signal} is not in the header ({})", .header.join(", "))]
    ColumnNotInHeader { signal: &'static str, column: String, header: Vec<String> },
    #[error(
        "column '{column}' (for {signal}) appears more than once in the header (columns {first} and {second}); \
         rename one of them"
    )]
    DuplicateColumn { signal: &'static str, column: String, first: usize, second: usize },
    #[error("row {row}: {found} fields, the header has {expected} (a delimiter missing or extra in this row?)")]
    FieldCount { row: u64, found: usize, expected: usize },
    #[error("row {row}, column '{column}': no value (an empty field); fill it in or remove the row")]
    EmptyField { row: u64, column: String },
    #[error("row {row}, column '{column}': '{value}' is not a number{}", decimal_comma_hint(.value))]
    NotANumber { row: u64, column: String, value: String },
    #[error(
        "row {row}, column '{column}': value {value} is not finite; a lost sample must be filled in or its row removed"
    )]
    NotFinite { row: u64, column: String, value: f64 },
    #[error("only {rows} data rows: at least 10 are needed")]
    TooFewRows { rows: usize },
    #[error(
        "row {row}: time {time} is not after the previous row's {previous} (rows out of order or duplicated); \
         sort the rows by time and remove duplicates"
    )]
    OutOfOrder { row: u64, time: f64, previous: f64 },
    #[error(
        "{signal} cannot be left out (--column {signal}=-): it is required; name its column with \
         --column {signal}=NAME"
    )]
    RequiredLeftOut { signal: &'static str },
    #[error(
        "row {row}: episode '{episode}' (column '{column}') appears again after other episodes (its first row \
         is {first_row}); the rows of one episode must be together: sort the file by episode, then by time"
    )]
    EpisodeNotContiguous { row: u64, episode: String, first_row: u64, column: String },
    #[error(
        "no episode of the {rows} rows has at least {min} samples between gaps of more than {} median \
         intervals: the record is too fragmented to simulate",
        crate::data::MAX_BRIDGED_GAP
    )]
    NoEpisodeLeft { rows: usize, min: usize },
    #[error(
        "{file} has the signals [{signals}], {first} has [{first_signals}]: the files of one identification \
         must have the same columns (give the same --column options a meaning in every file, or identify them \
         separately)"
    )]
    SignalsDiffer { file: String, signals: String, first: String, first_signals: String },
    #[error("row {row}: malformed CSV: {message}")]
    Malformed { row: u64, message: String },
}

/// " (a decimal comma? ...)" when `value` is a number written with a decimal comma.
fn decimal_comma_hint(value: &str) -> &'static str {
    if value.contains(',') && value.replacen(',', ".", 1).parse::<f64>().is_ok() {
        " (a decimal comma? write the number with a point, e.g. 0.5, not 0,5)"
    } else {
        ""
    }
}

/// A model parameter name that is not one of the plant FMU's parameters.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error("unknown model parameter '{name}' (the model's parameters: {})", crate::model::parameter_names().collect::<Vec<_>>().join(", "))]
pub struct UnknownParameter {
    pub name: String,
}

/// Why an identification cannot run on the data it was given.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum IdentifyError {
    #[error("--horizon must be > 0 s, got {horizon}")]
    Horizon { horizon: f64 },
    #[error("the record has {samples} samples: at least 10 are needed")]
    TooFewSamples { samples: usize },
    #[error("signal {signal} has {len} samples, time has {expected}: every signal needs one value per time")]
    SignalLength { signal: &'static str, len: usize, expected: usize },
    #[error(
        "episode '{name}' covers samples {start}..{end} of {samples}: episodes must follow each other without \
         gaps or overlaps and cover every sample"
    )]
    Segments { name: String, start: usize, end: usize, samples: usize },
    #[error(
        "the record gives only {windows} prediction windows of {horizon} s; at least 4 are needed (a longer \
         record or a shorter --horizon)"
    )]
    TooFewWindows { windows: usize, horizon: f64 },
    #[error("the nominal model cannot be simulated on this data (check the nominal parameters)")]
    NominalNotSimulable,
}
