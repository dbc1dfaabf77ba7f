//! Numeric CSV files a run or `kle3 train` wrote, read back (data sets, trajectories).

use std::path::Path;

/// A CSV of numbers: header names and rows (NaN for a cell that is not a number).
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    let text =
        kle3_core::text::read_text(path).map_err(|e| e.located(&path.display().to_string()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| format!("{}: empty file, expected a header line", path.display()))?
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    // A column named twice would be read by its first copy only, silently (the fit takes
    // columns by name).
    if let Some((j, i)) = super::params::first_repeat(&header) {
        return Err(format!(
            "{}:1: column `{}` is named twice (columns {} and {}); expected each column once",
            path.display(),
            header[i],
            j + 1,
            i + 1
        ));
    }
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        // A cell that is not a number (a text column such as `kept`) reads as NaN; the fit
        // names the row and column if it uses one.
        let row: Vec<f64> = line
            .split(',')
            .map(|c| c.trim().parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        if row.len() != header.len() {
            return Err(format!(
                "{}:{}: {} fields, the header has {}",
                path.display(),
                i + 2,
                row.len(),
                header.len()
            ));
        }
        rows.push(row);
    }
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_named_twice_is_refused_not_read_by_its_first_copy() {
        let p = std::env::temp_dir().join(format!("kle3-csv-twice-{}.csv", std::process::id()));
        std::fs::write(&p, "t,rooty,rooty\n0,1,2\n").unwrap();
        let e = read_csv(&p).unwrap_err();
        std::fs::remove_file(&p).unwrap();
        assert!(
            e.ends_with(
                ":1: column `rooty` is named twice (columns 2 and 3); expected each column once"
            ),
            "{e}"
        );
    }
}
