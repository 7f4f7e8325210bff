//! Measured data: a CSV log of a lab rig, read with the column names, units and angle
//! convention of the lab, and checked before anything is computed.

use crate::error::{IdentifyError, ReadError};
use std::collections::BTreeMap;

/// A measured time series in the plant's convention (SI, theta = 0 upright, bob towards +x).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    pub time: Vec<f64>,
    pub theta: Vec<f64>,
    /// Cart position; `None` means the cart was fixed.
    pub x: Option<Vec<f64>>,
    /// Force on the cart; `None` means no force.
    pub force: Option<Vec<f64>>,
    pub x_dot: Option<Vec<f64>>,
    pub theta_dot: Option<Vec<f64>>,
    /// The episodes of the record: separate runs of the same rig (several files, an `episode`
    /// column, or a record split at a long gap), each a contiguous range of samples. Empty
    /// means one episode over all samples (see [`Dataset::episodes`]). No prediction window
    /// and no local fit spans two episodes.
    pub segments: Vec<Segment>,
}

/// One episode of a record: samples `start..end` (end exclusive), with a name for reports
/// (the file, the episode column's value, or "part 2 of FILE").
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Segment {
    pub name: String,
    pub start: usize,
    pub end: usize,
}

/// How to read a lab's CSV.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadOptions {
    /// Our signal name -> the lab's column name (defaults: the same names).
    pub columns: BTreeMap<String, String>,
    /// Added to the measured angle to get theta from the upright, e.g. pi when the lab's zero is
    /// hanging down; applied after `theta_sign`.
    pub theta_offset: f64,
    /// -1 when the lab's angle grows the other way round.
    pub theta_sign: f64,
    /// Multiply each signal by this to get SI units (e.g. x=0.001 for a log in mm).
    pub scale: BTreeMap<String, f64>,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions { columns: BTreeMap::new(), theta_offset: 0.0, theta_sign: 1.0, scale: BTreeMap::new() }
    }
}

pub const SIGNALS: [&str; 6] = ["time", "theta", "x", "F", "x_dot", "theta_dot"];

/// The delimiter of a CSV text: of ',', ';' and tab, the one found (outside quotes) as often
/// on the header line as on the first data line, the most frequent if several are; failing
/// that, the most frequent on the header line; ',' for a header of one column. (Comparing
/// with a data line tells a ';' log with decimal commas, or a ',' inside a header name, from a
/// ',' delimiter.)
fn sniff_delimiter(text: &str) -> u8 {
    const CANDIDATES: [u8; 3] = [b',', b';', b'\t'];
    let mut lines = text.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let count = |line: &str| {
        let mut counts = [0usize; 3];
        let mut quoted = false;
        for b in line.bytes() {
            if b == b'"' {
                quoted = !quoted;
            } else if !quoted {
                if let Some(k) = CANDIDATES.iter().position(|&c| c == b) {
                    counts[k] += 1;
                }
            }
        }
        counts
    };
    let Some(header) = lines.next().map(count) else { return b',' };
    let data = lines.next().map(count);
    let best = |ok: &dyn Fn(usize) -> bool| {
        (0..3).filter(|&k| header[k] > 0 && ok(k)).max_by_key(|&k| (header[k], std::cmp::Reverse(k)))
    };
    let consistent = data.and_then(|d| best(&|k| d[k] == header[k]));
    consistent.or_else(|| best(&|_| true)).map_or(b',', |k| CANDIDATES[k])
}

/// Line numbers of the records of a CSV text. (The csv reader's own positions are where it
/// began reading a record, before the line ends and comment lines it skipped: one line early
/// after a comment, and for every row of a file with `\r\n` line ends.)
struct LineCounter<'a> {
    text: &'a [u8],
    /// Byte offset up to which newlines are counted, and the line there (1-based).
    pos: usize,
    line: u64,
}

impl LineCounter<'_> {
    /// The line on which the record that the reader began reading at byte `start` begins
    /// (records come in order). Lines are counted by '\n', as the csv reader does.
    fn line_of_record(&mut self, start: usize) -> u64 {
        let text = self.text;
        let mut p = start.max(self.pos).min(text.len());
        loop {
            match text.get(p) {
                Some(b'\r' | b'\n') => p += 1,
                Some(b'#') if p == 0 || matches!(text[p - 1], b'\n' | b'\r') => {
                    p = text[p..].iter().position(|&b| b == b'\n').map_or(text.len(), |k| p + k + 1);
                }
                _ => break,
            }
        }
        self.line += text[self.pos..p].iter().filter(|&&b| b == b'\n').count() as u64;
        self.pos = p;
        self.line
    }
}

/// The fields of a record, with the quotes of a quoted field that had spaces before its
/// opening quote (`a, "b"`: the csv reader takes such quotes literally) removed.
fn unquoted(record: csv::StringRecord) -> Vec<String> {
    record
        .iter()
        .map(|f| match f.strip_prefix('"').and_then(|f| f.strip_suffix('"')) {
            Some(inner) => inner.replace("\"\"", "\""),
            None => f.to_string(),
        })
        .collect()
}

/// Name of the optional column that labels each row's episode (`--column episode=NAME`).
pub const EPISODE: &str = "episode";

/// A time step longer than this many median sample intervals means samples are missing (the
/// shared cart-pole logs jitter by -10 % to +8 % around their 20.3 ms; a lost sample doubles
/// the step).
pub const MISSING_STEP: f64 = 1.5;
/// The longest gap that is bridged, in median sample intervals (up to 4 lost samples in a row):
/// the simulation steps across it with the logged input held, as it does between any two
/// samples, and the local fits of the start states use the logged times. A longer gap splits the
/// record into two episodes: over 5 intervals a pendulum near the upright (time constant some
/// 0.1 s on a lab rig sampled at 50 Hz) moves too far under a command nobody logged.
pub const MAX_BRIDGED_GAP: f64 = 5.0;
/// Fewest samples an episode needs to be kept (a shorter piece between two long gaps is left
/// out, with a note).
pub const MIN_EPISODE_SAMPLES: usize = 10;

/// What the reader did to a record beyond reading it, for the report: each one is a change to
/// the samples as logged, or a decision about them.
#[derive(Clone, Debug, PartialEq)]
pub enum Note {
    /// A short gap (samples missing) bridged inside an episode.
    GapBridged { episode: String, row: u64, gap: f64, median: f64 },
    /// A long gap: the record is split there; the next part starts at `row`.
    Split { episode: String, row: u64, gap: f64, median: f64 },
    /// The angle jumped by 2 pi (wrapped to one turn by the lab) and was unwrapped.
    Unwrapped { episode: String, jumps: usize },
    /// An episode too short to keep.
    LeftOut { episode: String, samples: usize, rows: (u64, u64) },
}

impl std::fmt::Display for Note {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Note::GapBridged { episode, row, gap, median } => write!(
                f,
                "{episode}: gap of {gap:.4} s before row {row} ({:.1} median intervals of {median:.4} s, about {} \
                 samples missing) bridged, the input held",
                gap / median,
                ((gap / median).round() as i64 - 1).max(1)
            ),
            Note::Split { episode, row, gap, median } => write!(
                f,
                "{episode}: gap of {gap:.4} s before row {row} ({:.1} median intervals of {median:.4} s, more than \
                 {MAX_BRIDGED_GAP}): the record is split there into two episodes",
                gap / median
            ),
            Note::Unwrapped { episode, jumps } => {
                write!(f, "{episode}: the angle jumps by 2 pi {jumps} times (wrapped by the logger): unwrapped")
            }
            Note::LeftOut { episode, samples, rows } => write!(
                f,
                "{episode} (rows {}-{}): only {samples} samples, fewer than {MIN_EPISODE_SAMPLES}: left out",
                rows.0, rows.1
            ),
        }
    }
}

/// A record as read: the data set with its episodes, and what the reader did to it.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    pub data: Dataset,
    pub notes: Vec<Note>,
    /// The median sample interval [s] (steps inside episodes).
    pub median_interval: f64,
}

/// Parse CSV text (see [`read_record`]) as one record named "record".
pub fn parse_csv(text: &str, opts: &ReadOptions) -> Result<Dataset, ReadError> {
    read_record(text, "record", opts).map(|r| r.data)
}

/// The signals (beyond time and theta) a record has, for comparing the files of one rig.
fn signals_present(d: &Dataset) -> Vec<&'static str> {
    [("x", d.x.is_some()), ("F", d.force.is_some()), ("x_dot", d.x_dot.is_some()), ("theta_dot", d.theta_dot.is_some())]
        .into_iter()
        .filter_map(|(s, p)| p.then_some(s))
        .collect()
}

/// Several records of one rig (e.g. one file per episode) as one record: their episodes one
/// after the other, each later one retimed to start one median interval after the previous
/// ends. Every record must have the same signals.
pub fn join(records: Vec<Record>) -> Result<Record, ReadError> {
    let mut records = records.into_iter();
    let Some(mut out) = records.next() else { return Err(ReadError::Empty) };
    let first_name = out.data.episodes()[0].name.clone();
    let first_signals = signals_present(&out.data);
    let mut intervals = vec![out.median_interval];
    for r in records {
        let name = r.data.episodes()[0].name.clone();
        let signals = signals_present(&r.data);
        if signals != first_signals {
            return Err(ReadError::SignalsDiffer {
                file: name,
                signals: signals.join(", "),
                first: first_name,
                first_signals: first_signals.join(", "),
            });
        }
        let d = &mut out.data;
        let n = d.time.len();
        let shift = d.time[n - 1] + r.median_interval - r.data.time[0];
        let segments = r.data.episodes();
        d.time.extend(r.data.time.iter().map(|t| t + shift));
        d.theta.extend(&r.data.theta);
        for (a, b) in [(&mut d.x, &r.data.x), (&mut d.force, &r.data.force), (&mut d.x_dot, &r.data.x_dot)] {
            if let (Some(a), Some(b)) = (a.as_mut(), b) {
                a.extend(b);
            }
        }
        if let (Some(a), Some(b)) = (d.theta_dot.as_mut(), &r.data.theta_dot) {
            a.extend(b);
        }
        if d.segments.is_empty() {
            d.segments = vec![Segment { name: first_name.clone(), start: 0, end: n }];
        }
        d.segments.extend(segments.into_iter().map(|s| Segment { start: s.start + n, end: s.end + n, ..s }));
        out.notes.extend(r.notes);
        intervals.push(r.median_interval);
    }
    intervals.sort_by(f64::total_cmp);
    out.median_interval = intervals[intervals.len() / 2];
    Ok(out)
}

/// Parse CSV text: a header line of column names, then one row per sample. Lines starting with
/// `#` are comments; blank lines are skipped; fields may be quoted and surrounded by spaces;
/// the delimiter is ',', ';' or tab (found from the header line, see [`sniff_delimiter`]);
/// line ends may be `\n` or `\r\n`. Errors name the row (the file's line number) or the
/// column.
///
/// Raw logs as labs write them: time may start anywhere and jitter (the simulation uses the
/// logged times); a gap of up to [`MAX_BRIDGED_GAP`] median intervals is bridged, a longer one
/// splits the record into episodes; an `episode` column (rows of one episode together, its
/// time may restart) makes each of its values an episode; an angle wrapped to one turn (all
/// values in [-pi, pi] or [0, 2 pi], jumps of more than pi between samples) is unwrapped.
/// `source` names the episodes ("FILE", "FILE episode 3", "FILE part 2"). What was done is in
/// [`Record::notes`].
pub fn read_record(text: &str, source: &str, opts: &ReadOptions) -> Result<Record, ReadError> {
    for key in opts.columns.keys() {
        if !SIGNALS.contains(&key.as_str()) && key != EPISODE {
            return Err(ReadError::UnknownSignal { signal: key.clone() });
        }
    }
    for key in opts.scale.keys() {
        if !SIGNALS.contains(&key.as_str()) {
            return Err(ReadError::UnknownSignal { signal: key.clone() });
        }
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(sniff_delimiter(text))
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .has_headers(false)
        .from_reader(text.as_bytes());
    // Records with their line numbers, blank lines (one empty field) left out.
    let mut lines = LineCounter { text: text.as_bytes(), pos: 0, line: 1 };
    let mut records = reader.records().filter_map(move |rec| {
        let start = |p: Option<&csv::Position>| p.map_or(0, |p| p.byte() as usize);
        match rec {
            Ok(r) if r.len() == 1 && r[0].is_empty() => None,
            Ok(r) => Some(Ok((lines.line_of_record(start(r.position())), unquoted(r)))),
            Err(e) => {
                let row = lines.line_of_record(start(e.position()));
                Some(Err(ReadError::Malformed { row, message: e.to_string() }))
            }
        }
    });
    let (_, header) = records.next().ok_or(ReadError::Empty)??;
    let names = header;
    let find = |signal: &'static str, wanted: &str| -> Result<Option<usize>, ReadError> {
        let mut found = names.iter().enumerate().filter(|(_, n)| *n == wanted).map(|(i, _)| i);
        match (found.next(), found.next()) {
            (Some(first), Some(second)) => Err(ReadError::DuplicateColumn {
                signal,
                column: wanted.to_string(),
                first: first + 1,
                second: second + 1,
            }),
            (found, _) => Ok(found),
        }
    };
    let mut index = BTreeMap::new();
    for signal in SIGNALS {
        let given = opts.columns.get(signal).map(String::as_str);
        let required = signal == "time" || signal == "theta";
        // `--column x=-`: the signal is not read even if a column has its name.
        if given == Some(LEFT_OUT) {
            if required {
                return Err(ReadError::RequiredLeftOut { signal });
            }
            continue;
        }
        let wanted = given.unwrap_or(signal);
        match find(signal, wanted)? {
            Some(i) => {
                index.insert(signal, i);
            }
            None if required => {
                return Err(ReadError::MissingColumn { signal, column: wanted.to_string(), header: names.clone() });
            }
            None if given.is_some() => {
                return Err(ReadError::ColumnNotInHeader { signal, column: wanted.to_string(), header: names.clone() });
            }
            None => {}
        }
    }
    let episode_column = match opts.columns.get(EPISODE).map(String::as_str) {
        Some(LEFT_OUT) => None,
        Some(column) => Some(find(EPISODE, column)?.ok_or_else(|| ReadError::ColumnNotInHeader {
            signal: EPISODE,
            column: column.to_string(),
            header: names.clone(),
        })?),
        None => find(EPISODE, EPISODE)?,
    };
    let mut cols: BTreeMap<&str, Vec<f64>> = index.keys().map(|k| (*k, Vec::new())).collect();
    // The file line of each data row, for the checks across rows, and its episode label.
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for rec in records {
        let (row, fields) = rec?;
        if fields.len() != names.len() {
            return Err(ReadError::FieldCount { row, found: fields.len(), expected: names.len() });
        }
        for (signal, &i) in &index {
            let (field, column) = (&fields[i], || names[i].clone());
            if field.is_empty() {
                return Err(ReadError::EmptyField { row, column: column() });
            }
            let v: f64 =
                field.parse().map_err(|_| ReadError::NotANumber { row, column: column(), value: field.to_string() })?;
            if !v.is_finite() {
                return Err(ReadError::NotFinite { row, column: column(), value: v });
            }
            cols.get_mut(signal).unwrap().push(v * opts.scale.get(*signal).copied().unwrap_or(1.0));
        }
        if let Some(i) = episode_column {
            if fields[i].is_empty() {
                return Err(ReadError::EmptyField { row, column: names[i].clone() });
            }
            labels.push(fields[i].clone());
        }
        rows.push(row);
    }
    let time = cols.remove("time").unwrap();
    if time.len() < 10 {
        return Err(ReadError::TooFewRows { rows: time.len() });
    }
    // Episodes as labelled: runs of rows with the same label, each label once.
    let mut labelled: Vec<(Option<String>, usize, usize)> = Vec::new();
    if episode_column.is_some() {
        for (i, label) in labels.iter().enumerate() {
            match labelled.last_mut() {
                Some((Some(l), _, end)) if l == label => *end = i + 1,
                _ => {
                    if let Some((Some(_), start, _)) = labelled.iter().find(|(l, _, _)| l.as_ref() == Some(label)) {
                        return Err(ReadError::EpisodeNotContiguous {
                            row: rows[i],
                            episode: label.clone(),
                            first_row: rows[*start],
                            column: names[episode_column.unwrap()].clone(),
                        });
                    }
                    labelled.push((Some(label.clone()), i, i + 1));
                }
            }
        }
    } else {
        labelled.push((None, 0, time.len()));
    }
    for &(_, start, end) in &labelled {
        for i in start + 1..end {
            if time[i] <= time[i - 1] {
                return Err(ReadError::OutOfOrder { row: rows[i], time: time[i], previous: time[i - 1] });
            }
        }
    }
    let mut dts: Vec<f64> =
        labelled.iter().flat_map(|&(_, start, end)| (start + 1..end).map(|i| time[i] - time[i - 1])).collect();
    if dts.is_empty() {
        return Err(ReadError::TooFewRows { rows: 1 });
    }
    dts.sort_by(f64::total_cmp);
    let median = dts[dts.len() / 2];
    // Cut each labelled episode at its long gaps; note the short ones.
    let mut notes = Vec::new();
    let mut pieces: Vec<(String, usize, usize)> = Vec::new();
    for (label, start, end) in labelled {
        let name = match label {
            Some(l) => format!("{source} {EPISODE} {l}"),
            None => source.to_string(),
        };
        let mut cuts = vec![start];
        for i in start + 1..end {
            let gap = time[i] - time[i - 1];
            if gap > MAX_BRIDGED_GAP * median {
                notes.push(Note::Split { episode: name.clone(), row: rows[i], gap, median });
                cuts.push(i);
            } else if gap > MISSING_STEP * median {
                notes.push(Note::GapBridged { episode: name.clone(), row: rows[i], gap, median });
            }
        }
        cuts.push(end);
        let parts = cuts.len() - 1;
        for (k, c) in cuts.windows(2).enumerate() {
            let piece = if parts > 1 { format!("{name} part {}", k + 1) } else { name.clone() };
            if c[1] - c[0] < MIN_EPISODE_SAMPLES {
                notes.push(Note::LeftOut { episode: piece, samples: c[1] - c[0], rows: (rows[c[0]], rows[c[1] - 1]) });
            } else {
                pieces.push((piece, c[0], c[1]));
            }
        }
    }
    if pieces.is_empty() {
        return Err(ReadError::NoEpisodeLeft { rows: time.len(), min: MIN_EPISODE_SAMPLES });
    }
    let mut theta_raw = cols.remove("theta").unwrap();
    // An angle logged modulo one turn: every value inside one turn's range.
    let wrapped = {
        let tol = 1e-3;
        let (lo, hi) = theta_raw.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let pi = std::f64::consts::PI;
        (lo >= -pi - tol && hi <= pi + tol) || (lo >= -tol && hi <= 2.0 * pi + tol)
    };
    if wrapped {
        for (name, start, end) in &pieces {
            let mut turns = 0.0;
            let mut jumps = 0;
            let mut previous = theta_raw[*start];
            for v in &mut theta_raw[start + 1..*end] {
                let raw = *v;
                let step = raw - previous;
                if step.abs() > std::f64::consts::PI {
                    turns -= (step / std::f64::consts::TAU).round();
                    jumps += 1;
                }
                previous = raw;
                *v = raw + turns * std::f64::consts::TAU;
            }
            if jumps > 0 {
                notes.push(Note::Unwrapped { episode: name.clone(), jumps });
            }
        }
    }
    let theta: Vec<f64> = theta_raw.into_iter().map(|v| opts.theta_sign * v + opts.theta_offset).collect();
    let theta_dot = cols.remove("theta_dot").map(|v| v.into_iter().map(|w| opts.theta_sign * w).collect());
    let full = Dataset {
        time,
        theta,
        x: cols.remove("x"),
        force: cols.remove("F"),
        x_dot: cols.remove("x_dot"),
        theta_dot,
        segments: Vec::new(),
    };
    // The kept pieces, one after the other; a later one retimed to follow the previous one
    // by one median interval (after a long gap, or when an episode's time restarts).
    let mut data = Dataset {
        x: full.x.as_ref().map(|_| Vec::new()),
        force: full.force.as_ref().map(|_| Vec::new()),
        x_dot: full.x_dot.as_ref().map(|_| Vec::new()),
        theta_dot: full.theta_dot.as_ref().map(|_| Vec::new()),
        ..Dataset::default()
    };
    for (name, start, end) in pieces {
        let shift = data.time.last().map_or(0.0, |last| last + median - full.time[start]);
        let begin = data.time.len();
        data.time.extend(full.time[start..end].iter().map(|t| t + shift));
        data.theta.extend(&full.theta[start..end]);
        for (a, b) in [
            (&mut data.x, &full.x),
            (&mut data.force, &full.force),
            (&mut data.x_dot, &full.x_dot),
            (&mut data.theta_dot, &full.theta_dot),
        ] {
            if let (Some(a), Some(b)) = (a.as_mut(), b) {
                a.extend(&b[start..end]);
            }
        }
        data.segments.push(Segment { name, start: begin, end: data.time.len() });
    }
    Ok(Record { data, notes, median_interval: median })
}

/// The column name that leaves a signal out (`--column x=-`).
pub const LEFT_OUT: &str = "-";

impl Dataset {
    /// The episodes: [`Dataset::segments`], or one episode "record" over all samples when it
    /// is empty.
    pub fn episodes(&self) -> Vec<Segment> {
        if self.segments.is_empty() {
            vec![Segment { name: "record".into(), start: 0, end: self.time.len() }]
        } else {
            self.segments.clone()
        }
    }

    /// Refuse a data set that cannot be identified: fewer than 10 samples, or a signal whose
    /// length differs from the time's (a data set built in code rather than read).
    pub fn check(&self) -> Result<(), IdentifyError> {
        let n = self.time.len();
        if n < 10 {
            return Err(IdentifyError::TooFewSamples { samples: n });
        }
        let signals = [
            ("theta", Some(&self.theta)),
            ("x", self.x.as_ref()),
            ("F", self.force.as_ref()),
            ("x_dot", self.x_dot.as_ref()),
            ("theta_dot", self.theta_dot.as_ref()),
        ];
        for (signal, v) in signals {
            if let Some(v) = v.filter(|v| v.len() != n) {
                return Err(IdentifyError::SignalLength { signal, len: v.len(), expected: n });
            }
        }
        let mut next = 0;
        for s in &self.segments {
            if s.start != next || s.end <= s.start || s.end > n {
                return Err(IdentifyError::Segments { name: s.name.clone(), start: s.start, end: s.end, samples: n });
            }
            next = s.end;
        }
        if !self.segments.is_empty() && next != n {
            return Err(IdentifyError::Segments { name: "(after the last)".into(), start: next, end: n, samples: n });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A valid log of `n` rows, 10 ms apart, as `time<d>theta` lines, with `header`.
    fn rows(header: &str, delimiter: &str, n: usize) -> Vec<String> {
        let mut rows = vec![header.to_string()];
        rows.extend((0..n).map(|i| format!("{}{delimiter}{}", i as f64 * 0.01, 0.1 + i as f64 * 1e-3)));
        rows
    }

    fn read(text: &str) -> Result<Dataset, ReadError> {
        parse_csv(text, &ReadOptions::default())
    }

    #[test]
    fn reads_renamed_columns_with_offset_and_sign() {
        let mut opts = ReadOptions { theta_offset: std::f64::consts::PI, theta_sign: -1.0, ..Default::default() };
        opts.columns.insert("theta".into(), "Theta1".into());
        let text = rows("time,Theta1", ",", 20).join("\n");
        let d = parse_csv(&text, &opts).unwrap();
        assert!((d.theta[0] - (std::f64::consts::PI - 0.1)).abs() < 1e-15);
        assert!(d.x.is_none() && d.force.is_none());
    }

    #[test]
    fn errors_name_the_row_or_column() {
        let base = rows("time,theta", ",", 20);
        assert!(read(&base.join("\n")).is_ok());
        let mut bad = base.clone();
        bad[5] = "0.04,nan".into();
        let e = read(&bad.join("\n")).unwrap_err();
        assert!(matches!(&e, ReadError::NotFinite { row: 6, column, .. } if column == "theta"), "{e}");
        assert!(e.to_string().contains("row 6") && e.to_string().contains("not finite"), "{e}");
        let mut swapped = base.clone();
        swapped.swap(3, 4);
        let e = read(&swapped.join("\n")).unwrap_err();
        assert!(matches!(e, ReadError::OutOfOrder { row: 5, .. }), "{e}");
        assert!(e.to_string().contains("row 5") && e.to_string().contains("out of order"), "{e}");
        let e = read("time,angle\n0,1\n").unwrap_err();
        let text = e.to_string();
        assert!(text.contains("'theta'") && text.contains("missing") && text.contains("time, angle"), "{text}");
        assert!(text.contains("--column theta=NAME"), "{text}");
        let mut short = base.clone();
        short[7] = "0.06".into();
        assert_eq!(read(&short.join("\n")).unwrap_err(), ReadError::FieldCount { row: 8, found: 1, expected: 2 });
        let mut empty = base.clone();
        empty[9] = "0.08,".into();
        assert_eq!(read(&empty.join("\n")).unwrap_err(), ReadError::EmptyField { row: 10, column: "theta".into() });
        let mut word = base.clone();
        word[9] = "0.08,abc".into();
        let e = read(&word.join("\n")).unwrap_err();
        assert_eq!(e, ReadError::NotANumber { row: 10, column: "theta".into(), value: "abc".into() });
        assert!(!e.to_string().contains("decimal comma"), "{e}");
        assert_eq!(read(&base[..8].join("\n")).unwrap_err(), ReadError::TooFewRows { rows: 7 });
        assert_eq!(read("# only a comment\n\n").unwrap_err(), ReadError::Empty);
    }

    #[test]
    fn bad_options_and_ambiguous_headers_are_refused() {
        let text = rows("time,theta", ",", 20).join("\n");
        let mut opts = ReadOptions::default();
        opts.scale.insert("angle".into(), 2.0);
        let e = parse_csv(&text, &opts).unwrap_err();
        assert_eq!(e, ReadError::UnknownSignal { signal: "angle".into() });
        assert!(e.to_string().contains("time, theta, x, F, x_dot, theta_dot"), "{e}");
        let mut opts = ReadOptions::default();
        opts.columns.insert("x".into(), "cart".into());
        let e = parse_csv(&text, &opts).unwrap_err();
        assert!(matches!(e, ReadError::ColumnNotInHeader { signal: "x", .. }), "{e}");
        let twice = rows("time,theta,theta", ",", 20).iter().map(|r| format!("{r},0")).collect::<Vec<_>>();
        let e = read(&twice.join("\n")).unwrap_err();
        assert_eq!(e, ReadError::DuplicateColumn { signal: "theta", column: "theta".into(), first: 2, second: 3 });
    }

    #[test]
    fn comment_lines_blank_lines_and_crlf_are_read_and_rows_keep_their_file_line() {
        let plain = read(&rows("time,theta", ",", 20).join("\n")).unwrap();
        let mut lines = rows("time,theta", ",", 20);
        lines.insert(0, "# rig 3, encoder 4096 counts".into());
        lines.insert(1, "".into());
        lines.insert(5, "# operator pushed the cart".into());
        lines.insert(8, "   ".into());
        let text = lines.join("\r\n") + "\r\n";
        assert_eq!(read(&text).unwrap(), plain);
        // The header is on line 3; comments and blank lines are counted in a row's number.
        let mut nan = lines.clone();
        nan[12] = "0.07,NaN".into();
        let e = read(&nan.join("\r\n")).unwrap_err();
        assert!(matches!(e, ReadError::NotFinite { row: 13, .. }), "{e}");
        let mut swapped = lines.clone();
        swapped.swap(13, 14);
        let e = read(&swapped.join("\r\n")).unwrap_err();
        assert!(matches!(e, ReadError::OutOfOrder { row: 15, .. }), "{e}");
    }

    #[test]
    fn quoted_names_spaces_bom_and_other_delimiters_are_read() {
        let plain = read(&rows("time,theta", ",", 20).join("\n")).unwrap();
        let quoted = "\u{feff}".to_string() + &rows("\"time\" , \"theta\"", " , ", 20).join("\n");
        assert_eq!(read(&quoted).unwrap(), plain);
        assert_eq!(read(&rows("time;theta", ";", 20).join("\n")).unwrap(), plain);
        assert_eq!(read(&rows("time\ttheta", "\t", 20).join("\n")).unwrap(), plain);
        // A ',' inside a quoted name is not a delimiter.
        let mut opts = ReadOptions::default();
        opts.columns.insert("theta".into(), "angle, from upright".into());
        let text = rows("time;\"angle, from upright\"", ";", 20).join("\n");
        assert_eq!(parse_csv(&text, &opts).unwrap(), plain);
    }

    #[test]
    fn the_delimiter_is_the_one_the_data_rows_share_with_the_header() {
        assert_eq!(sniff_delimiter("time,theta\n0,1\n"), b',');
        assert_eq!(sniff_delimiter("# a, b, c; d\ntime;theta\n0;1\n"), b';');
        assert_eq!(sniff_delimiter("time\ttheta\tx\n0\t1\t2\n"), b'\t');
        // A ',' in an unquoted header name, or decimal commas in a ';' log.
        assert_eq!(sniff_delimiter("time;theta [rad, encoder]\n0;1\n"), b';');
        assert_eq!(sniff_delimiter("time;theta\n0,001;1,5\n"), b';');
        // One column: nothing to find.
        assert_eq!(sniff_delimiter("time\n0\n"), b',');
    }

    #[test]
    fn a_decimal_comma_is_named_as_such() {
        let lines: Vec<String> = rows("time;theta", ";", 20).iter().map(|r| r.replace('.', ",")).collect();
        let e = read(&lines.join("\n")).unwrap_err();
        assert!(matches!(e, ReadError::NotANumber { row: 2, .. }), "{e}");
        assert!(e.to_string().contains("decimal comma"), "{e}");
    }

    fn record(text: &str, opts: &ReadOptions) -> Record {
        read_record(text, "log.csv", opts).unwrap()
    }

    #[test]
    fn time_may_start_anywhere_and_be_in_ms() {
        let lines: Vec<String> = std::iter::once("time,theta".to_string())
            .chain((0..20).map(|i| format!("{},{}", 39_379.0 + 20.0 * i as f64, 0.1)))
            .collect();
        let mut opts = ReadOptions::default();
        opts.scale.insert("time".into(), 1e-3);
        let r = record(&lines.join("\n"), &opts);
        assert!((r.data.time[0] - 39.379).abs() < 1e-12);
        assert!((r.median_interval - 0.02).abs() < 1e-12, "{}", r.median_interval);
        assert!(r.notes.is_empty(), "{:?}", r.notes);
    }

    #[test]
    fn a_short_gap_is_bridged_and_a_long_one_splits_the_record() {
        let base = rows("time,theta", ",", 40);
        // Rows 12 and 13 (file lines) lost: a step of 3 intervals before line 14.
        let mut short = base.clone();
        short.drain(12..14);
        let r = record(&short.join("\n"), &ReadOptions::default());
        assert_eq!(r.data.time.len(), 38);
        assert_eq!(r.data.episodes().len(), 1);
        match &r.notes[..] {
            [Note::GapBridged { row: 13, gap, .. }] => assert!((gap - 0.03).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
        assert!(r.notes[0].to_string().contains("about 2 samples missing"), "{}", r.notes[0]);
        // 6 rows lost: a step of 7 intervals splits; the second part follows the first by one
        // median interval.
        let mut long = base.clone();
        long.drain(15..21);
        let r = record(&long.join("\n"), &ReadOptions::default());
        let eps = r.data.episodes();
        assert_eq!(
            eps.iter().map(|e| (e.name.as_str(), e.start, e.end)).collect::<Vec<_>>(),
            [("log.csv part 1", 0, 14), ("log.csv part 2", 14, 34)]
        );
        assert!(matches!(&r.notes[..], [Note::Split { row: 16, .. }]), "{:?}", r.notes);
        assert!(r.notes[0].to_string().contains("split there into two episodes"), "{}", r.notes[0]);
        assert!((r.data.time[14] - r.data.time[13] - 0.01).abs() < 1e-12);
        assert_eq!(r.data.theta[14], 0.1 + 20.0 * 1e-3);
        assert!(r.data.check().is_ok());
        // A piece shorter than 10 samples between two long gaps is left out, by name.
        let mut two = rows("time,theta", ",", 50);
        two.drain(26..32);
        two.drain(15..21);
        let r = record(&two.join("\n"), &ReadOptions::default());
        assert_eq!(r.data.episodes().len(), 2);
        assert!(
            r.notes.iter().any(
                |n| matches!(n, Note::LeftOut { episode, samples: 5, rows: (16, 20) } if episode == "log.csv part 2")
            ),
            "{:?}",
            r.notes
        );
        // Nothing long enough at all.
        let sparse: Vec<String> = std::iter::once("time,theta".to_string())
            .chain((0..20).map(|i| format!("{},0.1", (i / 5) as f64 + (i % 5) as f64 * 0.01)))
            .collect();
        assert!(matches!(read(&sparse.join("\n")), Err(ReadError::NoEpisodeLeft { rows: 20, .. })));
    }

    #[test]
    fn a_wrapped_angle_is_unwrapped() {
        use std::f64::consts::{PI, TAU};
        // A pole turning through hanging at 3 rad/s, logged in (-pi, pi].
        let truth: Vec<f64> = (0..60).map(|i| 2.5 + 0.03 * i as f64).collect();
        let wrap = |v: f64| v - TAU * ((v + PI) / TAU).floor();
        let lines: Vec<String> = std::iter::once("time,angle".to_string())
            .chain(truth.iter().enumerate().map(|(i, v)| format!("{},{}", i as f64 * 0.01, wrap(*v))))
            .collect();
        let mut opts = ReadOptions { theta_sign: -1.0, ..Default::default() };
        opts.columns.insert("theta".into(), "angle".into());
        let r = record(&lines.join("\n"), &opts);
        for (a, b) in r.data.theta.iter().zip(&truth) {
            assert!((a + b).abs() < 1e-12, "{a} vs -{b}");
        }
        assert_eq!(r.notes, [Note::Unwrapped { episode: "log.csv".into(), jumps: 1 }]);
        // Not a wrapped log (values beyond one turn's range, e.g. degrees): left as logged.
        let deg: Vec<String> = std::iter::once("time,theta".to_string())
            .chain((0..20).map(|i| format!("{},{}", i as f64 * 0.01, if i < 10 { 175.0 } else { -175.0 })))
            .collect();
        let d = read(&deg.join("\n")).unwrap();
        assert_eq!(d.theta[15], -175.0);
    }

    #[test]
    fn an_episode_column_makes_episodes_whose_time_may_restart() {
        let mut lines = vec!["run,time,theta".to_string()];
        for run in ["a", "b"] {
            lines.extend((0..15).map(|i| format!("{run},{},{}", 5.0 + i as f64 * 0.01, 0.1)));
        }
        // 'run' is not the episode column unless named: time restarting is out of order.
        let e = parse_csv(&lines.join("\n"), &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, ReadError::OutOfOrder { row: 17, .. }), "{e}");
        let mut opts = ReadOptions::default();
        opts.columns.insert(EPISODE.into(), "run".into());
        let r = record(&lines.join("\n"), &opts);
        let eps = r.data.episodes();
        assert_eq!(
            eps.iter().map(|e| (e.name.as_str(), e.start, e.end)).collect::<Vec<_>>(),
            [("log.csv episode a", 0, 15), ("log.csv episode b", 15, 30)]
        );
        assert!((r.data.time[15] - r.data.time[14] - 0.01).abs() < 1e-12);
        // An episode's rows must be together.
        let mut mixed = lines.clone();
        mixed.push("a,9,0.1".into());
        let e = parse_csv(&mixed.join("\n"), &opts).unwrap_err();
        assert!(matches!(&e, ReadError::EpisodeNotContiguous { row: 32, first_row: 2, .. }), "{e}");
        assert!(e.to_string().contains("sort the file by episode"), "{e}");
        let mut missing = ReadOptions::default();
        missing.columns.insert(EPISODE.into(), "trial".into());
        assert!(matches!(
            parse_csv(&lines.join("\n"), &missing),
            Err(ReadError::ColumnNotInHeader { signal: EPISODE, .. })
        ));
    }

    #[test]
    fn records_of_one_rig_are_joined_as_episodes() {
        let a = record(&rows("time,theta", ",", 20).join("\n"), &ReadOptions::default());
        let b = read_record(&rows("time,theta", ",", 30).join("\n"), "other.csv", &ReadOptions::default()).unwrap();
        let j = join(vec![a, b]).unwrap();
        let eps = j.data.episodes();
        assert_eq!(
            eps.iter().map(|e| (e.name.as_str(), e.start, e.end)).collect::<Vec<_>>(),
            [("log.csv", 0, 20), ("other.csv", 20, 50)]
        );
        assert!(j.data.time.windows(2).all(|w| w[1] > w[0]));
        assert!(j.data.check().is_ok());
        let with_x = read_record(
            &rows("time,theta", ",", 20)
                .iter()
                .map(|r| format!("{r},0"))
                .collect::<Vec<_>>()
                .join("\n")
                .replacen("theta,0", "theta,x", 1),
            "x.csv",
            &ReadOptions::default(),
        )
        .unwrap();
        assert!(with_x.data.x.is_some());
        let a = record(&rows("time,theta", ",", 20).join("\n"), &ReadOptions::default());
        let e = join(vec![a, with_x]).unwrap_err();
        assert!(matches!(&e, ReadError::SignalsDiffer { file, .. } if file == "x.csv"), "{e}");
    }

    #[test]
    fn a_signal_can_be_left_out() {
        let text = rows("time,theta", ",", 20).iter().map(|r| format!("{r},0")).collect::<Vec<_>>().join("\n");
        let text = text.replacen("theta,0", "theta,x", 1);
        assert!(read(&text).unwrap().x.is_some());
        let mut opts = ReadOptions::default();
        opts.columns.insert("x".into(), LEFT_OUT.into());
        assert!(parse_csv(&text, &opts).unwrap().x.is_none());
        opts.columns.insert("theta".into(), LEFT_OUT.into());
        assert_eq!(parse_csv(&text, &opts).unwrap_err(), ReadError::RequiredLeftOut { signal: "theta" });
    }

    #[test]
    fn a_data_set_built_in_code_is_checked() {
        let d = Dataset { time: (0..20).map(f64::from).collect(), theta: vec![0.0; 20], ..Default::default() };
        assert!(d.check().is_ok());
        let short = Dataset { x: Some(vec![0.0; 19]), ..d.clone() };
        assert_eq!(short.check(), Err(IdentifyError::SignalLength { signal: "x", len: 19, expected: 20 }));
        let few = Dataset { time: vec![0.0; 3], theta: vec![0.0; 3], ..Default::default() };
        assert_eq!(few.check(), Err(IdentifyError::TooFewSamples { samples: 3 }));
    }
}
