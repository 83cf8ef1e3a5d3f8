//! Trajectories from CSV: rows `t, x, y, z` or `t, x, y, z, ax, ay, az` (seconds, metres, a
//! handle axis); an optional header line; `#` comments and blank lines are skipped.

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
    let (mut t, mut x, mut axis) = (Vec::new(), Vec::new(), Vec::new());
    let mut columns = None;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let Ok(values) = parsed else {
            if t.is_empty() && columns.is_none() {
                columns = Some(fields.len()); // a header
                continue;
            }
            return Err(fail(format!("line {}: not a number in '{line}'", i + 1)));
        };
        if values.len() != 4 && values.len() != 7 {
            return Err(fail(format!(
                "line {}: expected 4 (t,x,y,z) or 7 (t,x,y,z,ax,ay,az) columns, got {}",
                i + 1,
                values.len()
            )));
        }
        if let Some(c) = columns.filter(|&c| c != values.len()) {
            return Err(fail(format!(
                "line {}: {} columns, the header has {c}",
                i + 1,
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
}
