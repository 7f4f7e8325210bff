//! Measured data: a CSV log of a lab rig, read with the column names, units and angle
//! convention of the lab, and checked before anything is computed.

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

fn split(line: &str) -> Vec<&str> {
    line.split(',').map(|f| f.trim().trim_matches('"')).collect()
}

/// Parse CSV text. Errors name the row (1-based, counting the header as row 1) or the column.
pub fn parse_csv(text: &str, opts: &ReadOptions) -> Result<Dataset, String> {
    for key in opts.columns.keys().chain(opts.scale.keys()) {
        if !SIGNALS.contains(&key.as_str()) {
            return Err(format!("unknown signal '{key}' in a column option (known: {})", SIGNALS.join(", ")));
        }
    }
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (_, header) = lines.next().ok_or("the CSV file is empty")?;
    let names = split(header.trim_start_matches('\u{feff}'));
    let column_of = |signal: &str| -> Option<usize> {
        let wanted = opts.columns.get(signal).map(String::as_str).unwrap_or(signal);
        names.iter().position(|n| *n == wanted)
    };
    let mut index = BTreeMap::new();
    for signal in SIGNALS {
        match column_of(signal) {
            Some(i) => {
                index.insert(signal, i);
            }
            None if signal == "time" || signal == "theta" => {
                let wanted = opts.columns.get(signal).map(String::as_str).unwrap_or(signal);
                return Err(format!(
                    "required column '{wanted}' (for {signal}) is missing; the header has: {}",
                    names.join(", ")
                ));
            }
            None => {
                if let Some(c) = opts.columns.get(signal) {
                    return Err(format!("column '{c}' given for {signal} is not in the header ({})", names.join(", ")));
                }
            }
        }
    }
    let mut cols: BTreeMap<&str, Vec<f64>> = index.keys().map(|k| (*k, Vec::new())).collect();
    for (line_no, line) in lines {
        let row = line_no + 1;
        let fields = split(line);
        if fields.len() != names.len() {
            return Err(format!("row {row}: {} fields, the header has {}", fields.len(), names.len()));
        }
        for (signal, &i) in &index {
            let v: f64 = fields[i]
                .parse()
                .map_err(|_| format!("row {row}, column '{}': '{}' is not a number", names[i], fields[i]))?;
            if !v.is_finite() {
                return Err(format!("row {row}, column '{}': value {v} is not finite", names[i]));
            }
            cols.get_mut(signal).unwrap().push(v * opts.scale.get(*signal).copied().unwrap_or(1.0));
        }
    }
    let time = cols.remove("time").unwrap();
    if time.len() < 10 {
        return Err(format!("only {} data rows: at least 10 are needed", time.len()));
    }
    for i in 1..time.len() {
        if time[i] <= time[i - 1] {
            return Err(format!(
                "row {}: time {} is not after the previous row's {} (rows out of order or duplicated)",
                i + 2,
                time[i],
                time[i - 1]
            ));
        }
    }
    let mut dts: Vec<f64> = time.windows(2).map(|w| w[1] - w[0]).collect();
    dts.sort_by(f64::total_cmp);
    let median = dts[dts.len() / 2];
    for i in 1..time.len() {
        let dt = time[i] - time[i - 1];
        if dt > 2.5 * median {
            return Err(format!(
                "row {}: gap of {dt} s in time (the median sample interval is {median} s); split the file at the gap",
                i + 2
            ));
        }
    }
    let theta = cols.remove("theta").unwrap().into_iter().map(|v| opts.theta_sign * v + opts.theta_offset).collect();
    let theta_dot = cols.remove("theta_dot").map(|v| v.into_iter().map(|w| opts.theta_sign * w).collect());
    Ok(Dataset { time, theta, x: cols.remove("x"), force: cols.remove("F"), x_dot: cols.remove("x_dot"), theta_dot })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv(rows: &[&str]) -> String {
        rows.join("\n")
    }

    #[test]
    fn reads_renamed_columns_with_offset_and_sign() {
        let mut opts = ReadOptions { theta_offset: std::f64::consts::PI, theta_sign: -1.0, ..Default::default() };
        opts.columns.insert("theta".into(), "Theta1".into());
        let rows: Vec<String> = (0..20).map(|i| format!("{},{}", i as f64 * 0.01, 0.1)).collect();
        let text = format!("time,Theta1\n{}", rows.join("\n"));
        let d = parse_csv(&text, &opts).unwrap();
        assert!((d.theta[0] - (std::f64::consts::PI - 0.1)).abs() < 1e-15);
        assert!(d.x.is_none() && d.force.is_none());
    }

    #[test]
    fn errors_name_the_row_or_column() {
        let opts = ReadOptions::default();
        let base: Vec<String> = (0..20).map(|i| format!("{},{}", i as f64 * 0.01, 0.1)).collect();
        let mut rows = vec!["time,theta".to_string()];
        rows.extend(base.iter().cloned());
        let ok = csv(&rows.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(parse_csv(&ok, &opts).is_ok());
        let mut bad = rows.clone();
        bad[5] = "0.04,nan".into();
        let e = parse_csv(&bad.join("\n"), &opts).unwrap_err();
        assert!(e.contains("row 6") && e.contains("not finite"), "{e}");
        let mut swapped = rows.clone();
        swapped.swap(3, 4);
        let e = parse_csv(&swapped.join("\n"), &opts).unwrap_err();
        assert!(e.contains("row 5") && e.contains("out of order"), "{e}");
        let mut gap = rows.clone();
        gap.remove(10);
        gap.remove(10);
        let e = parse_csv(&gap.join("\n"), &opts).unwrap_err();
        assert!(e.contains("gap"), "{e}");
        let e = parse_csv("time,angle\n0,1\n", &opts).unwrap_err();
        assert!(e.contains("'theta'") && e.contains("missing"), "{e}");
    }
}
