//! Tables as CSV and NPY (NumPy's format, version 1.0: a small header, then little-endian
//! float64 rows), written to a temporary file and renamed, so an interrupted write never
//! leaves a half file under the final name.

use std::io::Write;
use std::path::Path;

/// Writes `bytes` to a temporary sibling and renames it to `path` (never a half file).
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    // `name.ext.partial`: siblings of one stem (workspace.csv, workspace.npy) never share it.
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    let tmp = path.with_file_name(name);
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// Writes `rows` (each `columns.len()` long) as CSV with a header line.
pub fn write_csv(path: &Path, columns: &[&str], rows: &[Vec<f64>]) -> std::io::Result<()> {
    let mut s = columns.join(",");
    s.push('\n');
    for r in rows {
        let line: Vec<String> = r
            .iter()
            .map(|v| {
                if v.is_finite() {
                    format!("{v:?}")
                } else {
                    "nan".into()
                }
            })
            .collect();
        s.push_str(&line.join(","));
        s.push('\n');
    }
    atomic_write(path, s.as_bytes())
}

/// NPY bytes of a row-major `rows × cols` float64 array.
#[must_use]
pub fn npy_bytes(rows: &[Vec<f64>], cols: usize) -> Vec<u8> {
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
        for v in r.iter().take(cols) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Writes an NPY file (see [`npy_bytes`]).
pub fn write_npy(path: &Path, rows: &[Vec<f64>], cols: usize) -> std::io::Result<()> {
    atomic_write(path, &npy_bytes(rows, cols))
}

/// Standard base64 (RFC 4648, with padding), for binary fields in JSON messages.
#[must_use]
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        s.push(A[(n >> 18) as usize & 63] as char);
        s.push(A[(n >> 12) as usize & 63] as char);
        s.push(if c.len() > 1 {
            A[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        s.push(if c.len() > 2 {
            A[n as usize & 63] as char
        } else {
            '='
        });
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_whole_files_and_leave_no_partial() {
        let dir = std::env::temp_dir().join(format!("hd2-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (csv, npy) = (dir.join("t.csv"), dir.join("t.npy"));
        std::fs::write(&csv, "old, longer than the new content\n").unwrap();
        write_csv(&csv, &["a", "b"], &[vec![1.0, f64::NAN]]).unwrap();
        write_npy(&npy, &[vec![1.0, 2.0]], 2).unwrap();
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), "a,b\n1.0,nan\n");
        let names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.ends_with(".partial")), "{names:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn npy_header_is_aligned_and_base64_matches_rfc_vectors() {
        let b = npy_bytes(&[vec![1.0, 2.0], vec![3.0, 4.0]], 2);
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(b.len(), 10 + hlen + 32);
        assert_eq!(
            f64::from_le_bytes(b[10 + hlen..18 + hlen].try_into().unwrap()),
            1.0
        );
        for (input, expected) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(input.as_bytes()), expected);
        }
    }
}
