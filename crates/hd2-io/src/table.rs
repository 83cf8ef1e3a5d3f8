//! Tables as CSV and NPY (NumPy's format, version 1.0: a small header, then little-endian
//! float64 rows), written to a temporary file and renamed, so an interrupted write never
//! leaves a half file under the final name.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to a uniquely named temporary sibling (`tempfile`: concurrent runs never
/// share one) and renames it to `path`, so an interrupted write never leaves a half file under
/// the final name; on any failure the temporary is removed.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut prefix = std::ffi::OsString::from(".");
    prefix.push(path.file_name().unwrap_or_default());
    prefix.push(".");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".partial");
    // An output file, not a secret: rw for everyone the umask allows (tempfile's default 0600
    // would leave figures and tables unreadable to others).
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let mut tmp = builder.tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// A table cell as text: the shortest round-trip decimal, and `nan`, `inf`, `-inf` for the
/// non-finite values (what `numpy.loadtxt`, `numpy.genfromtxt` and pandas read back), so a CSV
/// and the NPY of the same rows hold the same numbers.
#[must_use]
pub fn cell(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{v:?}")
    }
}

fn check_rows(rows: &[Vec<f64>], cols: usize) -> std::io::Result<()> {
    match rows.iter().position(|r| r.len() != cols) {
        Some(i) => Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "table row {i} has {} values, the table has {cols} columns",
                rows[i].len()
            ),
        )),
        None => Ok(()),
    }
}

/// Writes `rows` (each `columns.len()` long, else an `InvalidInput` error) as CSV with a
/// header line, through the `csv` crate (quoting where a name needs it).
pub fn write_csv(path: &Path, columns: &[&str], rows: &[Vec<f64>]) -> std::io::Result<()> {
    check_rows(rows, columns.len())?;
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(columns)?;
    for r in rows {
        w.write_record(r.iter().map(|&v| cell(v)))?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| std::io::Error::other(e.to_string()))?;
    atomic_write(path, &bytes)
}

/// NPY bytes of a row-major `rows × cols` float64 array; a row of another length is an
/// `InvalidInput` error (a ragged table would make a corrupt file).
pub fn npy_bytes(rows: &[Vec<f64>], cols: usize) -> std::io::Result<Vec<u8>> {
    check_rows(rows, cols)?;
    let dict = format!(
        "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}",
        rows.len(),
        cols
    );
    // magic (6) + version (2) + header length (2) + dict + padding + '\n' ≡ 0 (mod 64)
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = Vec::with_capacity(10 + header.len() + rows.len() * cols * 8);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for r in rows {
        for v in r {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// Writes an NPY file (see [`npy_bytes`]).
pub fn write_npy(path: &Path, rows: &[Vec<f64>], cols: usize) -> std::io::Result<()> {
    atomic_write(path, &npy_bytes(rows, cols)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_whole_files_and_leave_no_partial() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let (csv, npy) = (dir.join("t.csv"), dir.join("t.npy"));
        std::fs::write(&csv, "old, longer than the new content\n").unwrap();
        write_csv(&csv, &["a", "b"], &[vec![1.0, f64::NAN]]).unwrap();
        write_npy(&npy, &[vec![1.0, 2.0]], 2).unwrap();
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "a,b\n1.0,nan\n");
        write_csv(&csv, &["a", "b"], &[vec![f64::INFINITY, f64::NEG_INFINITY]]).unwrap();
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "a,b\ninf,-inf\n");
        // Ragged rows are refused, and the failed writes leave the old files and no temporary.
        assert!(write_csv(&csv, &["a", "b"], &[vec![1.0]]).is_err());
        let e = write_npy(&npy, &[vec![1.0, 2.0], vec![3.0]], 2).unwrap_err();
        assert!(e.to_string().contains("row 1 has 1 values"), "{e}");
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "a,b\ninf,-inf\n");
        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.ends_with(".partial")), "{names:?}");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&csv).unwrap().permissions().mode();
            assert_ne!(
                mode & 0o044,
                0,
                "readable by others (umask permitting): {mode:o}"
            );
        }
    }

    #[test]
    fn npy_header_is_aligned() {
        let b = npy_bytes(&[vec![1.0, 2.0], vec![3.0, 4.0]], 2).unwrap();
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(b.len(), 10 + hlen + 32);
        assert_eq!(
            f64::from_le_bytes(b[10 + hlen..18 + hlen].try_into().unwrap()),
            1.0
        );
    }
}
