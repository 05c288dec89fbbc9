//! A minimal CSV table: a header of snake_case column names, f64 rows.

use std::io::Write;

/// Write `header` then `rows` (every row as long as the header).
pub fn write_table(out: &mut impl Write, header: &[&str], rows: &[Vec<f64>]) -> std::io::Result<()> {
    writeln!(out, "{}", header.join(","))?;
    for r in rows {
        let line: Vec<String> = r.iter().map(|v| format!("{v:.9e}")).collect();
        writeln!(out, "{}", line.join(","))?;
    }
    Ok(())
}
