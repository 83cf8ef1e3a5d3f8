//! Serialisation helpers for the typed results: matrices as lists of rows (the layout every
//! reader of the JSON expects, `m[r][c]`), poses as 4 × 4 row lists. Non-finite numbers are
//! left to the format (JSON writes them as `null`).

use nalgebra::DMatrix;
use serde::Serializer;
use serde::ser::SerializeSeq;

use crate::lie::Se3;

/// One row of a matrix, serialised as a sequence without copying.
struct Row<'a>(&'a DMatrix<f64>, usize);

impl serde::Serialize for Row<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.ncols()))?;
        for c in 0..self.0.ncols() {
            seq.serialize_element(&self.0[(self.1, c)])?;
        }
        seq.end()
    }
}

/// A matrix as a list of rows.
pub(crate) struct Rows<'a>(pub(crate) &'a DMatrix<f64>);

impl serde::Serialize for Rows<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.0.nrows()))?;
        for r in 0..self.0.nrows() {
            seq.serialize_element(&Row(self.0, r))?;
        }
        seq.end()
    }
}

/// `serialize_with` for a matrix field: the matrix as a list of rows.
pub(crate) fn rows<S: Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&Rows(m), s)
}

/// A rigid transform as its 4 × 4 homogeneous matrix, row by row.
pub(crate) struct Pose<'a>(pub(crate) &'a Se3);

impl serde::Serialize for Pose<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // Sequences (not fixed-size arrays, which some formats write as tuples).
        let m = self.0.to_matrix();
        let mut seq = s.serialize_seq(Some(4))?;
        for r in 0..4 {
            let row = [m[(r, 0)], m[(r, 1)], m[(r, 2)], m[(r, 3)]];
            seq.serialize_element(&row[..])?;
        }
        seq.end()
    }
}

/// `serialize_with` for a 3-vector field, as `[x, y, z]`.
pub(crate) fn vector3<S: Serializer>(v: &nalgebra::Vector3<f64>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[v.x, v.y, v.z][..], s)
}

/// `deserialize_with` for a [`vector3`]-serialised field: `[x, y, z]` back to a vector.
pub(crate) fn vector3_from<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<nalgebra::Vector3<f64>, D::Error> {
    let [x, y, z] = <[f64; 3] as serde::Deserialize>::deserialize(d)?;
    Ok(nalgebra::Vector3::new(x, y, z))
}

/// `serialize_with` for a fixed-size array field, as a sequence (not a tuple: Python readers
/// get a list, as from JSON).
pub(crate) fn array_seq<S: Serializer, T: serde::Serialize, const N: usize>(
    v: &[T; N],
    s: S,
) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&v[..], s)
}
