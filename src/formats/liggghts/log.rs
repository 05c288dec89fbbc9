//! LIGGGHTS log files and stdout: thermo blocks, errors, warnings, lost atoms and loop times.
//!
//! Lines as LIGGGHTS 3.8.0 writes them (`thermo_style custom step atoms ke cpu`):
//!
//! ```text
//!     Step    Atoms         KinEng            CPU
//!        0       20              0              0
//!     1000       20  3.2862664e-08    0.001445502
//! WARNING: Lost atoms: original 13 current 13 (./src/thermo.cpp:454)
//!     5000       13  5.7715627e-07    0.006911316
//! Loop time of 0.00797998 on 1 procs for 6000 steps with 13 atoms, finish time Sun Dec 13 20:18:51 2026
//! ERROR: Unknown command: frobnicate all 3 (./src/input.cpp:259)
//! ERROR on proc 0: Invalid atom type in Atoms section of data file (./src/atom_vec_sphere.cpp:1066)
//! ERROR: Lost atoms: original 13 current 13 (./src/thermo.cpp:445)
//! ```
//!
//! A `WARNING:` line may interrupt a thermo block on stdout (the log file does not get the
//! warning); it does not end the block. Some errors span several lines until the source
//! location, e.g. `ERROR: Mesh (id floor): All 1 mesh elements have been lost ...` followed by
//! four lines and ` (./src/multi_node_mesh_parallel_I.h:605)`; they are joined.

use std::path::Path;

/// One thermo table: a header line and the numeric rows under it (one `run`).
#[derive(Debug, Clone, PartialEq)]
pub struct ThermoBlock {
    /// Column names as printed, e.g. `["Step", "Atoms", "KinEng", "CPU"]`.
    pub columns: Vec<String>,
    /// Rows of values in column order.
    pub rows: Vec<Vec<f64>>,
    /// 1-based line number of the header.
    pub line: usize,
}

impl ThermoBlock {
    /// Index of a column (exact name as printed).
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

/// An `ERROR:` or `ERROR on proc N:` message.
#[derive(Debug, Clone, PartialEq)]
pub struct LogError {
    /// The rank for `ERROR on proc N:`; `None` for `ERROR:` (all ranks).
    pub proc: Option<u32>,
    /// The message without the `ERROR...:` prefix and without the source location; lines of a
    /// multi-line error joined with `\n`.
    pub message: String,
    /// The source location, e.g. `./src/input.cpp:259`, when printed.
    pub location: Option<String>,
    /// 1-based line number of the `ERROR` line.
    pub line: usize,
}

/// A `WARNING:` message.
#[derive(Debug, Clone, PartialEq)]
pub struct LogWarning {
    /// The message without `WARNING: ` and without the source location.
    pub message: String,
    /// The source location, e.g. `./src/thermo.cpp:454`, when printed.
    pub location: Option<String>,
    /// 1-based line number.
    pub line: usize,
}

/// A `Lost atoms: original N current M` message.
///
/// LIGGGHTS 3.8.0 prints the atom count after the loss for both numbers
/// (`original 13 current 13` when 20 became 13), so compare with the thermo `Atoms` column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LostAtoms {
    /// The `original` number.
    pub original: u64,
    /// The `current` number.
    pub current: u64,
    /// True for the `ERROR` form (`thermo_modify lost error`), false for the `WARNING` form.
    pub fatal: bool,
    /// 1-based line number.
    pub line: usize,
}

/// A `Loop time of X on N procs for S steps with A atoms` line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopTime {
    /// Wall time of the run, s.
    pub seconds: f64,
    /// MPI ranks.
    pub procs: u32,
    /// Steps run.
    pub steps: u64,
    /// Atoms at the end.
    pub atoms: u64,
    /// 1-based line number.
    pub line: usize,
}

/// Everything read from one log.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LiggghtsLog {
    /// Thermo blocks in order (one per `run`).
    pub thermo: Vec<ThermoBlock>,
    /// The first error, if any.
    pub error: Option<LogError>,
    /// All warnings in order.
    pub warnings: Vec<LogWarning>,
    /// Lost-atom messages (warnings and errors) in order.
    pub lost_atoms: Vec<LostAtoms>,
    /// Loop-time lines in order.
    pub loops: Vec<LoopTime>,
}

impl LiggghtsLog {
    /// The last value printed in `column` (exact name, e.g. `KinEng`), from the last block that
    /// has that column and at least one row.
    pub fn last_value(&self, column: &str) -> Option<f64> {
        self.thermo.iter().rev().find_map(|b| {
            let i = b.column(column)?;
            b.rows.last().and_then(|r| r.get(i).copied())
        })
    }
}

/// Read and parse a log file.
pub fn read_log(path: impl AsRef<Path>) -> Result<LiggghtsLog, std::io::Error> {
    let bytes = std::fs::read(path)?;
    Ok(parse_log(&String::from_utf8_lossy(&bytes)))
}

/// If `line` is a thermo header (first word `Step`, every word an identifier such as `KinEng`,
/// `c_ke`, `v_t` or `c_f[2]`), its column names.
pub fn is_thermo_header(line: &str) -> Option<Vec<String>> {
    let words: Vec<&str> = line.split_whitespace().collect();
    if words.first() != Some(&"Step") {
        return None;
    }
    let ident = |w: &str| {
        let mut c = w.chars();
        c.next().is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
            && c.all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '_' | '[' | ']'))
    };
    words.iter().all(|w| ident(w)).then(|| words.iter().map(|w| w.to_string()).collect())
}

/// If `line` is a thermo row for `header` (as many numbers as columns), its values.
pub fn parse_thermo_line(header: &[String], line: &str) -> Option<Vec<f64>> {
    let v: Vec<f64> = line.split_whitespace().map(|w| w.parse::<f64>().ok()).collect::<Option<_>>()?;
    (!v.is_empty() && v.len() == header.len()).then_some(v)
}

/// Split a trailing ` (./src/file.cpp:123)` source location off a message.
fn split_location(text: &str) -> (&str, Option<&str>) {
    let t = text.trim_end();
    if let Some(body) = t.strip_suffix(')') {
        if let Some(open) = body.rfind('(') {
            let loc = &body[open + 1..];
            let looks = loc.rsplit_once(':').is_some_and(|(f, n)| {
                f.contains('.') && !f.contains(' ') && !n.is_empty() && n.chars().all(|c| c.is_ascii_digit())
            });
            if looks {
                return (t[..open].trim_end(), Some(loc));
            }
        }
    }
    (t, None)
}

/// `Lost atoms: original N current M` anywhere in `message`.
fn lost_numbers(message: &str) -> Option<(u64, u64)> {
    let rest = &message[message.find("Lost atoms: original ")? + "Lost atoms: original ".len()..];
    let mut w = rest.split_whitespace();
    let original = w.next()?.parse().ok()?;
    (w.next()? == "current").then_some(())?;
    let current = w.next()?.trim_end_matches([',', '.']).parse().ok()?;
    Some((original, current))
}

/// `Loop time of X on N procs for S steps with A atoms...`.
fn loop_time(line: &str, number: usize) -> Option<LoopTime> {
    let w: Vec<&str> = line.strip_prefix("Loop time of ")?.split_whitespace().collect();
    if w.len() < 8 || w[1] != "on" || w[3] != "procs" || w[4] != "for" || w[6] != "steps" || w[7] != "with" {
        return None;
    }
    Some(LoopTime {
        seconds: w[0].parse().ok()?,
        procs: w[2].parse().ok()?,
        steps: w[5].parse().ok()?,
        atoms: w.get(8)?.parse().ok()?,
        line: number,
    })
}

/// `ERROR: msg` or `ERROR on proc N: msg`: the rank and the message.
fn error_prefix(line: &str) -> Option<(Option<u32>, &str)> {
    if let Some(m) = line.strip_prefix("ERROR: ") {
        return Some((None, m));
    }
    let rest = line.strip_prefix("ERROR on proc ")?;
    let (n, m) = rest.split_once(':')?;
    Some((Some(n.trim().parse().ok()?), m.trim_start()))
}

/// Parse a whole log or captured stdout. Never fails: unknown lines are skipped.
pub fn parse_log(text: &str) -> LiggghtsLog {
    let lines: Vec<&str> = text.lines().collect();
    let mut log = LiggghtsLog::default();
    let mut block: Option<ThermoBlock> = None;
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        let number = i + 1;
        i += 1;
        if let Some(b) = block.as_mut() {
            if let Some(v) = parse_thermo_line(&b.columns, line) {
                b.rows.push(v);
                continue;
            }
            if !line.starts_with("WARNING") {
                log.thermo.extend(block.take());
            }
        }
        if let Some(columns) = is_thermo_header(line) {
            log.thermo.extend(block.take());
            block = Some(ThermoBlock { columns, rows: Vec::new(), line: number });
            continue;
        }
        if let Some(m) = line.strip_prefix("WARNING: ") {
            let (message, location) = split_location(m);
            if let Some((original, current)) = lost_numbers(message) {
                log.lost_atoms.push(LostAtoms { original, current, fatal: false, line: number });
            }
            log.warnings.push(LogWarning {
                message: message.to_string(),
                location: location.map(str::to_string),
                line: number,
            });
            continue;
        }
        if let Some((proc, m)) = error_prefix(line) {
            let mut full = m.trim_end().to_string();
            let mut located = split_location(&full).1.is_some();
            // A multi-line error continues until its source location.
            let mut j = i;
            while !located && j < lines.len() && j < i + 8 {
                let next = lines[j];
                let t = next.trim();
                if t.is_empty() || t.starts_with("---") || t.starts_with("ERROR") || t.starts_with("WARNING") {
                    break;
                }
                full.push('\n');
                full.push_str(next.trim_end());
                j += 1;
                located = split_location(next).1.is_some();
            }
            if located {
                i = j;
            } else {
                full = m.trim_end().to_string();
            }
            let (message, location) = split_location(&full);
            if let Some((original, current)) = lost_numbers(message) {
                log.lost_atoms.push(LostAtoms { original, current, fatal: true, line: number });
            }
            if log.error.is_none() {
                log.error = Some(LogError {
                    proc,
                    message: message.to_string(),
                    location: location.map(str::to_string),
                    line: number,
                });
            }
            continue;
        }
        if let Some(l) = loop_time(line, number) {
            log.loops.push(l);
        }
    }
    log.thermo.extend(block.take());
    log
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_rows() {
        let h = is_thermo_header("    Step    Atoms         KinEng            CPU ").expect("header");
        assert_eq!(h, ["Step", "Atoms", "KinEng", "CPU"]);
        assert!(is_thermo_header("Step 100 is done").is_none());
        assert!(is_thermo_header("Steps Atoms").is_none());
        assert_eq!(is_thermo_header("Step c_ke[1] v_t").map(|h| h.len()), Some(3));
        assert_eq!(
            parse_thermo_line(&h, "    1000       20  3.2862664e-08    0.001445502 "),
            Some(vec![1000.0, 20.0, 3.2862664e-08, 0.001445502])
        );
        assert_eq!(parse_thermo_line(&h, "1000 20 3"), None);
        assert_eq!(parse_thermo_line(&h, "Loop time of 0.1 on 1 procs"), None);
    }

    #[test]
    fn warning_inside_block_and_multiline_error() {
        let t = "    Step    Atoms         KinEng            CPU \n       0       20              0              0 \n\
WARNING: Lost atoms: original 13 current 13 (./src/thermo.cpp:454)\n    5000       13  5.7715627e-07    0.006911316 \n\
Loop time of 0.00797998 on 1 procs for 6000 steps with 13 atoms, finish time Sun Dec 13 20:18:51 2026\n\
ERROR: Mesh (id floor): All 1 mesh elements have been lost / left the domain. \nPlease use 'boundary m m m'\n\
     (gives indication)\n (./src/multi_node_mesh_parallel_I.h:605)\nERROR: second (./src/a.cpp:1)\n";
        let log = parse_log(t);
        assert_eq!(log.thermo.len(), 1);
        assert_eq!(log.thermo[0].rows.len(), 2);
        assert_eq!(log.last_value("Atoms"), Some(13.0));
        assert_eq!(log.lost_atoms, [LostAtoms { original: 13, current: 13, fatal: false, line: 3 }]);
        assert_eq!(log.loops[0], LoopTime { seconds: 0.00797998, procs: 1, steps: 6000, atoms: 13, line: 5 });
        let e = log.error.expect("error");
        assert_eq!(e.line, 6);
        assert_eq!(e.location.as_deref(), Some("./src/multi_node_mesh_parallel_I.h:605"));
        assert!(e.message.starts_with("Mesh (id floor): All 1 mesh elements") && e.message.contains("boundary m m m"));
    }

    #[test]
    fn error_on_proc() {
        let log = parse_log(
            "ERROR on proc 1: Invalid atom type in Atoms section of data file (./src/atom_vec_sphere.cpp:1066)\n",
        );
        let e = log.error.expect("error");
        assert_eq!((e.proc, e.message.as_str()), (Some(1), "Invalid atom type in Atoms section of data file"));
        let log = parse_log("ERROR: Lost atoms: original 13 current 13 (./src/thermo.cpp:445)");
        assert!(log.lost_atoms[0].fatal);
        assert_eq!(log.error.map(|e| e.proc), Some(None));
    }
}
