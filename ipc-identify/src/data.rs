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

/// Parse CSV text: a header line of column names, then one row per sample. Lines starting with
/// `#` are comments; blank lines are skipped; fields may be quoted and surrounded by spaces;
/// the delimiter is ',', ';' or tab (found from the header line, see [`sniff_delimiter`]);
/// line ends may be `\n` or `\r\n`. Errors name the row (the file's line number) or the
/// column.
pub fn parse_csv(text: &str, opts: &ReadOptions) -> Result<Dataset, ReadError> {
    for key in opts.columns.keys().chain(opts.scale.keys()) {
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
    let mut index = BTreeMap::new();
    for signal in SIGNALS {
        let wanted = opts.columns.get(signal).map(String::as_str).unwrap_or(signal);
        let mut found = names.iter().enumerate().filter(|(_, n)| *n == wanted).map(|(i, _)| i);
        match (found.next(), found.next()) {
            (Some(first), Some(second)) => {
                return Err(ReadError::DuplicateColumn {
                    signal,
                    column: wanted.to_string(),
                    first: first + 1,
                    second: second + 1,
                })
            }
            (Some(i), None) => {
                index.insert(signal, i);
            }
            (None, _) if signal == "time" || signal == "theta" => {
                return Err(ReadError::MissingColumn { signal, column: wanted.to_string(), header: names });
            }
            (None, _) => {
                if opts.columns.contains_key(signal) {
                    return Err(ReadError::ColumnNotInHeader { signal, column: wanted.to_string(), header: names });
                }
            }
        }
    }
    let mut cols: BTreeMap<&str, Vec<f64>> = index.keys().map(|k| (*k, Vec::new())).collect();
    // The file line of each data row, for the checks across rows.
    let mut rows = Vec::new();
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
        rows.push(row);
    }
    let time = cols.remove("time").unwrap();
    if time.len() < 10 {
        return Err(ReadError::TooFewRows { rows: time.len() });
    }
    for i in 1..time.len() {
        if time[i] <= time[i - 1] {
            return Err(ReadError::OutOfOrder { row: rows[i], time: time[i], previous: time[i - 1] });
        }
    }
    let mut dts: Vec<f64> = time.windows(2).map(|w| w[1] - w[0]).collect();
    dts.sort_by(f64::total_cmp);
    let median = dts[dts.len() / 2];
    for i in 1..time.len() {
        let dt = time[i] - time[i - 1];
        if dt > 2.5 * median {
            return Err(ReadError::Gap { row: rows[i], gap: dt, median });
        }
    }
    let theta = cols.remove("theta").unwrap().into_iter().map(|v| opts.theta_sign * v + opts.theta_offset).collect();
    let theta_dot = cols.remove("theta_dot").map(|v| v.into_iter().map(|w| opts.theta_sign * w).collect());
    Ok(Dataset {
        time,
        theta,
        x: cols.remove("x"),
        force: cols.remove("F"),
        x_dot: cols.remove("x_dot"),
        theta_dot,
        segments: Vec::new(),
    })
}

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
        let mut gap = base.clone();
        gap.remove(10);
        gap.remove(10);
        let e = read(&gap.join("\n")).unwrap_err();
        assert!(matches!(e, ReadError::Gap { row: 11, .. }), "{e}");
        assert!(e.to_string().contains("split the file at the gap"), "{e}");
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
