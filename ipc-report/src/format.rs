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
    format!("{x:.decimals$}")
}

/// An angle in radians, shown in degrees (3 significant digits).
pub fn deg(rad: f64) -> String {
    sig(rad.to_degrees(), 3)
}

/// A length in metres, shown in millimetres (3 significant digits).
pub fn mm(m: f64) -> String {
    sig(m * 1e3, 3)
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
    if !x.is_finite() {
        String::new()
    } else if x != 0.0 && x.abs() < 1e-4 {
        format!("{x:e}")
    } else {
        format!("{x}")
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
