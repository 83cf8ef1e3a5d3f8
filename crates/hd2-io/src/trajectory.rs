//! Trajectories from CSV: rows `t, x, y, z` or `t, x, y, z, ax, ay, az` (seconds, metres, a
//! handle axis), read with the `csv` crate (quoted fields, surrounding spaces); a UTF-8
//! byte-order mark (Excel's "CSV UTF-8") is dropped; `#` comments and blank lines are skipped.
//! The tracking controller drives the handle *point*; the axis columns set the handle's axis
//! at the start pose (the first row's), and the later rows' axes are read, validated and kept
//! but do not steer the run.
//!
//! **Header detection**: the first record is a header when *none* of its fields is a number,
//! data when *all* are; a first record with some numbers and some text is an error naming the
//! line, so a data row is never taken for a header (and lost) silently.

use std::path::Path;

use hd2_core::track::Trajectory;
use nalgebra::Vector3;

/// A CSV file that could not be read; names the file and the line.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct CsvError {
    /// The file.
    pub file: String,
    /// Line and problem.
    pub message: String,
}

/// Parses CSV text into a [`Trajectory::Samples`].
pub fn trajectory_from_csv_str(text: &str, file: &str) -> Result<Trajectory, CsvError> {
    let fail = |message: String| CsvError {
        file: file.into(),
        message,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let (mut t, mut x, mut axis) = (Vec::new(), Vec::new(), Vec::new());
    let mut columns = None;
    let mut first = true;
    for record in reader.records() {
        let record = record.map_err(|e| fail(format!("not valid CSV: {e}")))?;
        let line = record.position().map_or(0, csv::Position::line);
        if record.iter().all(str::is_empty) {
            continue;
        }
        let joined = || record.iter().collect::<Vec<_>>().join(",");
        let parsed: Vec<Option<f64>> = record.iter().map(|f| f.parse::<f64>().ok()).collect();
        let numbers = parsed.iter().filter(|v| v.is_some()).count();
        if first {
            first = false;
            if numbers == 0 {
                columns = Some(parsed.len()); // a header
                continue;
            }
            if numbers < parsed.len() {
                return Err(fail(format!(
                    "line {line}: mixes numbers and text ('{}'): neither a header (no numbers) nor a data row",
                    joined()
                )));
            }
        }
        let Some(values) = parsed.into_iter().collect::<Option<Vec<f64>>>() else {
            return Err(fail(format!("line {line}: not a number in '{}'", joined())));
        };
        if values.len() != 4 && values.len() != 7 {
            return Err(fail(format!(
                "line {line}: expected 4 (t,x,y,z) or 7 (t,x,y,z,ax,ay,az) columns, got {}",
                values.len()
            )));
        }
        if let Some(c) = columns.filter(|&c| c != values.len()) {
            return Err(fail(format!(
                "line {line}: {} columns, the header has {c}",
                values.len()
            )));
        }
        columns = Some(values.len());
        t.push(values[0]);
        x.push(Vector3::new(values[1], values[2], values[3]));
        if values.len() == 7 {
            axis.push(Vector3::new(values[4], values[5], values[6]));
        }
    }
    let axis = (!axis.is_empty()).then_some(axis);
    Trajectory::from_samples(t, x, axis).map_err(|e| fail(e.to_string()))
}

/// Reads a CSV trajectory file.
pub fn trajectory_from_csv(path: &Path) -> Result<Trajectory, CsvError> {
    let text = std::fs::read_to_string(path).map_err(|e| CsvError {
        file: path.display().to_string(),
        message: format!("cannot read: {e}"),
    })?;
    trajectory_from_csv_str(&text, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_header_comments_and_axes() {
        let t = trajectory_from_csv_str(
            "t,x,y,z,ax,ay,az\n# c\n0,0,0,0,0,1,0\n1,0.1,0,0,0,1,0\n",
            "a.csv",
        )
        .unwrap();
        assert_eq!(t.duration(), 1.0);
        assert_eq!(t.start_axis(), Some(Vector3::y()));
        let e = trajectory_from_csv_str("0,0,0,0\n1,0,0\n", "b.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("b.csv") && e.contains("line 2"), "{e}");
        let e = trajectory_from_csv_str("0,0,0,0\n0,1,0,0\n", "c.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("increase"), "{e}");
        let e = trajectory_from_csv_str("0,0,0,0\n1,a,0,0\n", "d.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("not a number"), "{e}");
    }

    #[test]
    fn bom_quotes_and_headerless_excel_files_keep_every_row() {
        // Excel's "CSV UTF-8": a byte-order mark, no header, CRLF line ends.
        let t = trajectory_from_csv_str(
            "\u{feff}0,0.2,-0.15,-0.05\r\n1,0.21,-0.15,-0.05\r\n",
            "e.csv",
        )
        .unwrap();
        assert_eq!(t.duration(), 1.0);
        assert_eq!(t.desired(0.0).0, Vector3::new(0.2, -0.15, -0.05));
        // A quoted header and quoted numbers.
        let t = trajectory_from_csv_str(
            "\"t\",\"x\",\"y\",\"z\"\n\"0\",0,0,0\n\"2\",0,0,1\n",
            "f.csv",
        )
        .unwrap();
        assert_eq!(t.duration(), 2.0);
        // A first row that is half numbers is neither header nor data: an error, not a lost row.
        let e = trajectory_from_csv_str("0,0.2,abc,0.1\n1,0,0,0\n", "g.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 1") && e.contains("mixes numbers and text"),
            "{e}"
        );
    }
}
