//! AdditiveFOAM-style scan-path files: one line per path point,
//! `mode x y z power parameter` (SI units), an optional header line first.
//!
//! - mode 0: a line from the previous point to (x, y) at `parameter` m/s;
//! - mode 1: a spot at (x, y) held for `parameter` s (power 0 is a jump or pause).
//!
//! The z column is read and ignored: the beam points along -z.

use serde::Serialize;

/// One straight piece of the path at constant power. A zero-duration
/// segment is a jump.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Segment {
    /// Start point (x, y), m.
    pub from: [f64; 2],
    /// End point (x, y), m.
    pub to: [f64; 2],
    /// Beam power during the segment, W.
    pub power: f64,
    /// Start time, s.
    pub t_start: f64,
    /// Duration, s.
    pub duration: f64,
}

/// A scan-path line that cannot be read.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("scan path line {line}: {message}")]
pub struct ScanPathError {
    /// 1-based line number.
    pub line: usize,
    pub message: String,
}

/// Parse a scan-path file's text.
pub fn parse_scan_path(text: &str) -> Result<Vec<Segment>, ScanPathError> {
    let mut segments = Vec::new();
    let mut time = 0.0;
    let mut at: Option<[f64; 2]> = None;
    for (n, raw) in text.lines().enumerate() {
        let line = n + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let words: Vec<&str> = content.split_whitespace().collect();
        let nums: Result<Vec<f64>, _> = words.iter().map(|w| w.parse::<f64>()).collect();
        let nums = match nums {
            Ok(v) => v,
            // A header line (e.g. `Mode X(m) Y(m) Z(m) Power(W) tParam`) is allowed first.
            Err(_) if segments.is_empty() && at.is_none() => continue,
            Err(_) => return Err(ScanPathError { line, message: format!("expected 6 numbers, found `{content}`") }),
        };
        if nums.len() != 6 {
            return Err(ScanPathError {
                line,
                message: format!("expected 6 columns (mode x y z power parameter), found {}", nums.len()),
            });
        }
        let (mode, p, power, param) = (nums[0], [nums[1], nums[2]], nums[4], nums[5]);
        if !(power.is_finite() && power >= 0.0) {
            return Err(ScanPathError { line, message: format!("power {power} W must be >= 0") });
        }
        if !p.iter().all(|v| v.is_finite()) {
            return Err(ScanPathError { line, message: "coordinates must be finite".into() });
        }
        match mode as i64 {
            0 if mode == 0.0 => {
                if !(param.is_finite() && param > 0.0) {
                    return Err(ScanPathError { line, message: format!("line speed {param} m/s must be > 0") });
                }
                let from = at.unwrap_or(p);
                let len = ((p[0] - from[0]).powi(2) + (p[1] - from[1]).powi(2)).sqrt();
                let duration = len / param;
                segments.push(Segment { from, to: p, power, t_start: time, duration });
                time += duration;
            }
            1 if mode == 1.0 => {
                if !(param.is_finite() && param >= 0.0) {
                    return Err(ScanPathError { line, message: format!("dwell time {param} s must be >= 0") });
                }
                let from = at.unwrap_or(p);
                if from != p {
                    segments.push(Segment { from, to: p, power: 0.0, t_start: time, duration: 0.0 });
                }
                if param > 0.0 {
                    segments.push(Segment { from: p, to: p, power, t_start: time, duration: param });
                }
                time += param;
            }
            _ => {
                return Err(ScanPathError { line, message: format!("mode must be 0 (line) or 1 (spot), found {mode}") })
            }
        }
        at = Some(p);
    }
    if segments.is_empty() {
        return Err(ScanPathError { line: text.lines().count().max(1), message: "no path segments".into() });
    }
    Ok(segments)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_bad_mode_with_line() {
        let e = parse_scan_path("2 0 0 0 100 1\n").unwrap_err();
        assert_eq!(e.line, 1);
        assert!(e.message.contains("mode"));
    }
}
