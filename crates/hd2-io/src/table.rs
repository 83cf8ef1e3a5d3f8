//! Tables as CSV and NPY (NumPy's format, version 1.0: a small header, then little-endian
//! float64 rows), written to a temporary file and renamed, so an interrupted write never
//! leaves a half file under the final name.

use std::io::Write;
use std::path::{Path, PathBuf};

/// A file being written under a uniquely named temporary sibling (`.<name>.XXXX.partial`;
/// `tempfile`: concurrent runs never share one), buffered, and renamed to its final name by
/// [`AtomicFile::commit`] only, so an interrupted write never leaves a half file under the
/// final name; dropped without a commit (an error, a panic), the temporary is removed.
pub struct AtomicFile {
    tmp: std::io::BufWriter<tempfile::NamedTempFile>,
    path: PathBuf,
}

impl AtomicFile {
    /// Starts writing `path` (its folder must exist).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let mut prefix = std::ffi::OsString::from(".");
        prefix.push(path.file_name().unwrap_or_default());
        prefix.push(".");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".partial");
        // An output file, not a secret: rw for everyone the umask allows (tempfile's default
        // 0600 would leave figures and tables unreadable to others).
        #[cfg(unix)]
        builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
        let tmp = builder.tempfile_in(dir).map_err(|e| named(path, e))?;
        Ok(Self {
            tmp: std::io::BufWriter::with_capacity(1 << 16, tmp),
            path: path.to_path_buf(),
        })
    }

    /// The final path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A second handle on the temporary file, from its start, for reading back what was
    /// written (after a flush).
    pub fn reopen(&self) -> std::io::Result<std::fs::File> {
        self.tmp
            .get_ref()
            .reopen()
            .map_err(|e| named(&self.path, e))
    }

    /// Flushes, syncs and renames the file to its final name, which must hold nothing or a plain
    /// regular file ([`crate::files::ensure_replaceable`]).
    pub fn commit(self) -> std::io::Result<()> {
        let path = self.path;
        let tmp = self
            .tmp
            .into_inner()
            .map_err(|e| named(&path, e.into_error()))?;
        tmp.as_file().sync_all().map_err(|e| named(&path, e))?;
        // Never rename over a link, a device or a hard-linked file (that would replace what it
        // stands for); a plain file or nothing only.
        crate::files::ensure_replaceable(&path)?;
        tmp.persist(&path).map_err(|e| named(&path, e.error))?;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.tmp.write(buf).map_err(|e| named(&self.path, e))
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.tmp.flush().map_err(|e| named(&self.path, e))
    }
}

/// `e` with the file's path in front, keeping its kind (and so the OS cause).
fn named(path: &Path, e: std::io::Error) -> std::io::Error {
    if e.to_string().starts_with(&path.display().to_string()) {
        return e;
    }
    std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// Writes `bytes` as `path` through an [`AtomicFile`]: the whole file appears, or none.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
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
    let header = npy_header(rows.len(), cols);
    let mut out = Vec::with_capacity(header.len() + rows.len() * cols * 8);
    out.extend_from_slice(&header);
    for r in rows {
        for v in r {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// The NPY 1.0 header of a C-order `rows × cols` float64 array: magic, version, length, the
/// dict, padded with spaces so the data starts at a multiple of 64 bytes.
fn npy_header(rows: usize, cols: usize) -> Vec<u8> {
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // magic (6) + version (2) + header length (2) + dict + padding + '\n' ≡ 0 (mod 64)
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let mut out = Vec::with_capacity(10 + header.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out
}

/// Writes an NPY file (see [`npy_bytes`]).
pub fn write_npy(path: &Path, rows: &[Vec<f64>], cols: usize) -> std::io::Result<()> {
    atomic_write(path, &npy_bytes(rows, cols)?)
}

/// Reads back an NPY table this module wrote (float64, C order, `cols` columns), a row at a
/// time in constant memory: `f` sees each row in order. Errors name the file: not NPY, another
/// layout, or a truncated file.
pub fn for_each_npy_row(
    path: &Path,
    cols: usize,
    f: &mut dyn FnMut(&[f64]),
) -> std::io::Result<()> {
    let file = std::fs::File::open(path).map_err(|e| named(path, e))?;
    read_npy_rows(file, path, cols, None, f)
}

/// The rows of an NPY table read from `file` (named `path` in errors): the first `limit` rows
/// when given, else every row the header announces.
fn read_npy_rows(
    file: std::fs::File,
    path: &Path,
    cols: usize,
    limit: Option<usize>,
    f: &mut dyn FnMut(&[f64]),
) -> std::io::Result<()> {
    use std::io::Read;
    let bad = |what: String| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("{}: {what}", path.display()),
        )
    };
    let mut r = std::io::BufReader::with_capacity(1 << 16, file);
    let mut head = [0u8; 10];
    r.read_exact(&mut head).map_err(|e| named(path, e))?;
    if &head[..8] != b"\x93NUMPY\x01\x00" {
        return Err(bad("not an NPY 1.0 file".into()));
    }
    let mut dict = vec![0u8; usize::from(u16::from_le_bytes([head[8], head[9]]))];
    r.read_exact(&mut dict).map_err(|e| named(path, e))?;
    let dict = String::from_utf8_lossy(&dict);
    let shape = dict
        .split("'shape': (")
        .nth(1)
        .and_then(|t| t.split(')').next())
        .ok_or_else(|| bad("no shape in the header".into()))?;
    let dims: Vec<usize> = shape
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().map_err(|_| bad(format!("shape ({shape})"))))
        .collect::<std::io::Result<_>>()?;
    if !dict.contains("'descr': '<f8'")
        || dict.contains("'fortran_order': True")
        || dims.len() != 2
        || dims[1] != cols
    {
        return Err(bad(format!(
            "expected a C-order float64 table of {cols} columns, the header says {dict}"
        )));
    }
    let mut bytes = vec![0u8; 8 * cols];
    let mut row = vec![0.0; cols];
    let n = limit.map_or(dims[0], |l| l.min(dims[0]));
    for i in 0..n {
        r.read_exact(&mut bytes)
            .map_err(|e| bad(format!("row {i} of {}: {e}", dims[0])))?;
        for (v, b) in row.iter_mut().zip(bytes.chunks_exact(8)) {
            *v = f64::from_le_bytes(b.try_into().expect("8 bytes"));
        }
        f(&row);
    }
    Ok(())
}

/// Writes typed records as a CSV table at `csv` (header: [`Record::names`]) and, with `npy`,
/// the same rows as an NPY table: both streamed row by row (no copy of the table) and each
/// appearing under its name whole, when it is complete.
///
/// [`Record::names`]: hd2_core::record::Record::names
pub fn write_records<R: hd2_core::record::Record>(
    csv: &Path,
    npy: Option<&Path>,
    records: &[R],
) -> std::io::Result<()> {
    let names = R::names();
    let mut c = CsvStream::create(csv, &names)?;
    let mut n = npy
        .map(|p| NpyStream::create(p, records.len(), names.len()))
        .transpose()?;
    for r in records {
        let row = r.row();
        c.row(row.as_ref())?;
        if let Some(n) = &mut n {
            n.row(row.as_ref())?;
        }
    }
    c.commit()?;
    n.map_or(Ok(()), NpyStream::commit)
}

/// A CSV table written row by row (the same cells as [`write_csv`]) through an
/// [`AtomicFile`]: it appears under its name at [`CsvStream::commit`], whole.
pub struct CsvStream {
    w: csv::Writer<AtomicFile>,
    cols: usize,
}

impl CsvStream {
    /// Starts `path` with its header line.
    pub fn create(path: &Path, columns: &[&str]) -> std::io::Result<Self> {
        let mut w = csv::Writer::from_writer(AtomicFile::create(path)?);
        w.write_record(columns)?;
        Ok(Self {
            w,
            cols: columns.len(),
        })
    }

    /// Appends one row (`columns.len()` values, else an `InvalidInput` error).
    pub fn row(&mut self, row: &[f64]) -> std::io::Result<()> {
        if row.len() != self.cols {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "a table row has {} values, the table has {} columns",
                    row.len(),
                    self.cols
                ),
            ));
        }
        self.w.write_record(row.iter().map(|&v| cell(v)))?;
        Ok(())
    }

    /// Finishes the file and gives it its name.
    pub fn commit(self) -> std::io::Result<()> {
        self.w
            .into_inner()
            .map_err(|e| std::io::Error::other(e.to_string()))?
            .commit()
    }
}

/// An NPY table of a known size (`rows × cols`, in the header) written row by row through an
/// [`AtomicFile`]; [`NpyStream::commit`] refuses a table with fewer or more rows.
pub struct NpyStream {
    f: AtomicFile,
    rows: usize,
    cols: usize,
    written: usize,
}

impl NpyStream {
    /// Starts `path` for `rows × cols` float64 values.
    pub fn create(path: &Path, rows: usize, cols: usize) -> std::io::Result<Self> {
        let mut f = AtomicFile::create(path)?;
        f.write_all(&npy_header(rows, cols))?;
        Ok(Self {
            f,
            rows,
            cols,
            written: 0,
        })
    }

    /// Appends one row (`cols` values, and no more rows than announced).
    pub fn row(&mut self, row: &[f64]) -> std::io::Result<()> {
        if row.len() != self.cols || self.written == self.rows {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "{}: row {} of {} values for a {} × {} table",
                    self.f.path().display(),
                    self.written,
                    row.len(),
                    self.rows,
                    self.cols
                ),
            ));
        }
        for v in row {
            self.f.write_all(&v.to_le_bytes())?;
        }
        self.written += 1;
        Ok(())
    }

    /// Hands the rows written so far to `f`, in order, read back from the file being written
    /// (flushed first; constant memory): how a sweep streamed to disk is replayed for its
    /// exact medians before the file gets its name.
    pub fn for_each_row(&mut self, f: &mut dyn FnMut(&[f64])) -> std::io::Result<()> {
        self.f.flush()?;
        let file = self.f.reopen()?;
        read_npy_rows(file, self.f.path(), self.cols, Some(self.written), f)
    }

    /// Finishes the file and gives it its name, when every announced row was written.
    pub fn commit(self) -> std::io::Result<()> {
        if self.written != self.rows {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "{}: {} rows written of the {} announced",
                    self.f.path().display(),
                    self.written,
                    self.rows
                ),
            ));
        }
        self.f.commit()
    }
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

    /// The streams write exactly the bytes of the whole-table writers, appear only at commit,
    /// and leave nothing when dropped or short.
    #[test]
    fn streams_match_whole_writes_and_appear_only_when_committed() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let rows = vec![
            vec![1.0, f64::NAN],
            vec![f64::INFINITY, -0.5],
            vec![3.0, 4.0],
        ];
        write_csv(&dir.join("a.csv"), &["a", "b"], &rows).unwrap();
        write_npy(&dir.join("a.npy"), &rows, 2).unwrap();
        let mut c = CsvStream::create(&dir.join("b.csv"), &["a", "b"]).unwrap();
        let mut n = NpyStream::create(&dir.join("b.npy"), 3, 2).unwrap();
        for r in &rows {
            c.row(r).unwrap();
            n.row(r).unwrap();
        }
        assert!(c.row(&[1.0]).is_err() && n.row(&[1.0, 2.0]).is_err());
        assert!(!dir.join("b.csv").exists() && !dir.join("b.npy").exists());
        c.commit().unwrap();
        n.commit().unwrap();
        for f in ["csv", "npy"] {
            let (a, b) = (dir.join(format!("a.{f}")), dir.join(format!("b.{f}")));
            assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap(), "{f}");
        }
        // Read back row by row: the rows written; a wrong width or a cut file is an error.
        let mut back = Vec::new();
        for_each_npy_row(&dir.join("b.npy"), 2, &mut |r| back.push(r.to_vec())).unwrap();
        assert_eq!(format!("{back:?}"), format!("{rows:?}"));
        assert!(for_each_npy_row(&dir.join("b.npy"), 3, &mut |_| {}).is_err());
        let full = std::fs::read(dir.join("b.npy")).unwrap();
        std::fs::write(dir.join("cut.npy"), &full[..full.len() - 4]).unwrap();
        let e = for_each_npy_row(&dir.join("cut.npy"), 2, &mut |_| {}).unwrap_err();
        assert!(e.to_string().contains("cut.npy: row 2 of 3"), "{e}");
        assert!(for_each_npy_row(&dir.join("b.csv"), 2, &mut |_| {}).is_err());
        std::fs::remove_file(dir.join("cut.npy")).unwrap();
        let mut short = NpyStream::create(&dir.join("c.npy"), 3, 2).unwrap();
        short.row(&rows[0]).unwrap();
        let e = short.commit().unwrap_err();
        assert!(
            e.to_string().contains("c.npy: 1 rows written of the 3"),
            "{e}"
        );
        drop(CsvStream::create(&dir.join("d.csv"), &["a"]).unwrap());
        let names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 4, "{names:?}");
        // An error names the file and keeps the OS cause.
        let e = AtomicFile::create(&dir.join("no/such/folder/x.csv"))
            .err()
            .unwrap();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        assert!(e.to_string().contains("no/such/folder/x.csv"), "{e}");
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
