//! Numbers formatted for people (reports) and for machines (CSV cells).

/// `x` with `n` significant digits (scientific below 1e-3); "n/a" when not finite.
pub fn sig(x: f64, n: usize) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    if x == 0.0 {
        return "0".into();
    }
    if x.abs() < 1e-3 {
        return format!("{:.*e}", n.saturating_sub(1), x);
    }
    let mag = x.abs().log10().floor() as i32;
    let decimals = (n as i32 - 1 - mag).max(0) as usize;
    let s = format!("{x:.decimals$}");
    // Rounded up to the next power of ten (0.9996 to "1.000"): one decimal fewer, so that the
    // digits shown stay `n` ("1.00").
    match s.trim_start_matches('-').parse::<f64>() {
        Ok(v) if decimals > 0 && v >= 10f64.powi(mag + 1) => format!("{x:.*}", decimals - 1),
        _ => s,
    }
}

/// [`sig`] with its sign always shown ("+0.412", "-0.0310"): a correlation, a z value, where
/// the sign is the finding.
pub fn signed(x: f64, n: usize) -> String {
    let s = sig(x, n);
    if x > 0.0 && x.is_finite() {
        format!("+{s}")
    } else {
        s
    }
}

/// `x` as exactly as f64 keeps it (the shortest form that reads back to the same number),
/// exponent notation below 1e-4: a value meant to be copied, such as an FMU start value;
/// "n/a" when not finite.
pub fn exact(x: f64) -> String {
    if !x.is_finite() {
        "n/a".into()
    } else if x != 0.0 && x.abs() < 1e-4 {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `x` with at most `n` significant digits and no trailing zeros: a value someone typed or a
/// parameter (0.7, 8, 0.1396, 1.5e-5); "n/a" when not finite.
pub fn short(x: f64, n: usize) -> String {
    let s = sig(x, n);
    let (mantissa, exponent) = match s.split_once('e') {
        Some((m, e)) => (m.to_string(), format!("e{e}")),
        None => (s, String::new()),
    };
    let mantissa = if mantissa.contains('.') {
        mantissa.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        mantissa
    };
    format!("{mantissa}{exponent}")
}

/// `x` with `n` significant digits, or "0" when |x| is below `resolution` (in the unit shown): a
/// residual of 2e-14 mm is no motion at all, and a reader should see 0, not an exponent.
pub fn resolved(x: f64, n: usize, resolution: f64) -> String {
    if x.is_finite() && x.abs() < resolution {
        return "0".into();
    }
    sig(x, n)
}

/// Smallest angle the reports show, in degrees (0.001°, a thousandth of the encoder's 0.088°
/// step); smaller residuals print as 0.
pub const DEG_RESOLUTION: f64 = 1e-3;
/// Smallest length the reports show, in millimetres (1 µm); smaller residuals print as 0.
pub const MM_RESOLUTION: f64 = 1e-3;

/// An angle in radians, shown in degrees (3 significant digits; below 0.001° as 0). Reports
/// give every angle in degrees.
pub fn deg(rad: f64) -> String {
    resolved(rad.to_degrees(), 3, DEG_RESOLUTION)
}

/// A length in metres, shown in millimetres (3 significant digits; below 1 µm as 0).
pub fn mm(m: f64) -> String {
    resolved(m * 1e3, 3, MM_RESOLUTION)
}

/// `a / b` with 3 digits, "n/a" when b is 0.
pub fn ratio(a: f64, b: f64) -> String {
    if b == 0.0 {
        "n/a".into()
    } else {
        sig(a / b, 3)
    }
}

/// Shortest round-trip form, exponent notation below 1e-4; empty when not finite (a CSV cell).
pub fn csv_number(x: f64) -> String {
    if x.is_finite() {
        exact(x)
    } else {
        String::new()
    }
}

/// A CSV field, quoted when it holds a delimiter, a quote or a line break.
pub fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(2.054, 3), "2.05");
        assert_eq!(sig(2630.4, 4), "2630");
        assert_eq!(sig(0.0123456, 3), "0.0123");
        assert_eq!(sig(0.0, 3), "0");
        assert_eq!(sig(1.5e-5, 3), "1.50e-5");
        assert_eq!(sig(f64::NAN, 3), "n/a");
        // Rounding up to the next power of ten keeps n digits.
        assert_eq!(sig(0.99996, 3), "1.00");
        assert_eq!(sig(-9.9996, 3), "-10.0");
        assert_eq!(sig(99.99, 3), "100");
        assert_eq!(sig(0.9994, 3), "0.999");
    }

    #[test]
    fn short_drops_trailing_zeros() {
        assert_eq!(short(0.7, 4), "0.7");
        assert_eq!(short(8.0, 4), "8");
        assert_eq!(short(0.13962634015954636, 4), "0.1396");
        assert_eq!(short(2630.0, 4), "2630");
        assert_eq!(short(1.5e-5, 3), "1.5e-5");
        assert_eq!(short(-0.25, 3), "-0.25");
        assert_eq!(short(f64::INFINITY, 3), "n/a");
    }

    #[test]
    fn residuals_below_the_resolution_are_zero() {
        assert_eq!(mm(2.09e-17), "0");
        assert_eq!(deg(5.80e-15), "0");
        assert_eq!(deg(2.28e-4_f64.to_radians()), "0");
        assert_eq!(mm(1.39e-3), "1.39");
        assert_eq!(deg(0.0755_f64.to_radians()), "0.0755");
        assert_eq!(mm(f64::NAN), "n/a");
    }

    #[test]
    fn signs_and_exact_values() {
        assert_eq!(signed(0.41234, 3), "+0.412");
        assert_eq!(signed(-0.031, 3), "-0.0310");
        assert_eq!(signed(0.0, 3), "0");
        assert_eq!(signed(f64::NAN, 3), "n/a");
        assert_eq!(exact(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(exact(3.0), "3");
        assert_eq!(exact(-2.5e-7), "-2.5e-7");
        assert_eq!(exact(f64::NEG_INFINITY), "n/a");
    }

    #[test]
    fn csv_cells() {
        assert_eq!(csv_number(f64::INFINITY), "");
        assert_eq!(csv_number(2.5e-5), "2.5e-5");
        assert_eq!(csv_number(0.25), "0.25");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
