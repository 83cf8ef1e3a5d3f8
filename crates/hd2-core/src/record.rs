//! One column schema per record: the typed records a workflow streams ([`StepRecord`],
//! [`PoseMeasures`], [`ToleranceAt`], [`DesignScore`]) name their columns, units and fields
//! once, here, and every table, column array and log message is built from that schema:
//! the CSV/NPY writers (`hd2_io::table::write_records`), Python's column arrays and the MCAP
//! `/metrics` message.
//!
//! A record's row is its columns in [`Record::COLUMNS`] order; consecutive columns that share
//! a [`Column::field`] are one field of the record (a vector's components), which Python gives
//! as one `(n, width)` array and `/metrics` as one object.
//!
//! [`StepRecord`]: crate::track::StepRecord
//! [`PoseMeasures`]: crate::workspace::PoseMeasures
//! [`ToleranceAt`]: crate::workspace::ToleranceAt
//! [`DesignScore`]: crate::design::DesignScore

use std::ops::Range;

use crate::error::{Error, Result};

/// One column of a record's table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Column {
    /// The column's name (the CSV header cell).
    pub name: &'static str,
    /// Its unit: `m`, `rad`, `s`, `m³`, `1` (dimensionless), `m|rad` (a mixed residual), or
    /// empty for a flag, a code or an index.
    pub unit: &'static str,
    /// The record field it belongs to (consecutive columns of one field are its components).
    pub field: &'static str,
}

/// Shorthand for a [`Column`] in the schemas below.
pub(crate) const fn col(name: &'static str, unit: &'static str, field: &'static str) -> Column {
    Column { name, unit, field }
}

/// A typed record with a fixed column schema.
///
/// Identity: for every record `r` whose fields the columns hold in full,
/// `R::from_row(r.row().as_ref()) == Ok(r)`.
pub trait Record: Sized {
    /// The record's name in messages ("workspace row").
    const NAME: &'static str;
    /// The columns, in row order.
    const COLUMNS: &'static [Column];
    /// One row: `COLUMNS.len()` values (a fixed array, so writing a row does not allocate).
    type Row: AsRef<[f64]>;

    /// The record as one row, in [`COLUMNS`](Self::COLUMNS) order.
    fn row(&self) -> Self::Row;

    /// The record from one row (the inverse of [`row`](Self::row)).
    ///
    /// # Errors
    /// A row of another length, or a value a column cannot hold (a flag other than 0 or 1, an
    /// unknown code), named with the record and the column.
    fn from_row(row: &[f64]) -> Result<Self>;

    /// The column names, in row order (the CSV header).
    #[must_use]
    fn names() -> Vec<&'static str> {
        Self::COLUMNS.iter().map(|c| c.name).collect()
    }

    /// The record's fields: each name, unit and the range of its columns, in row order.
    #[must_use]
    fn fields() -> Vec<(&'static str, &'static str, Range<usize>)> {
        let mut out: Vec<(&'static str, &'static str, Range<usize>)> = Vec::new();
        for (i, c) in Self::COLUMNS.iter().enumerate() {
            match out.last_mut() {
                Some((f, _, r)) if *f == c.field => r.end = i + 1,
                _ => out.push((c.field, c.unit, i..i + 1)),
            }
        }
        out
    }
}

/// The schema's column `name` of `R`: its index in the row and its [`Column`].
///
/// # Errors
/// [`Error::InvalidArgument`] naming the record and its columns when `R` has no such column.
pub fn find_column<R: Record>(name: &str) -> Result<(usize, Column)> {
    R::COLUMNS
        .iter()
        .position(|c| c.name == name)
        .map(|i| (i, R::COLUMNS[i]))
        .ok_or_else(|| Error::InvalidArgument {
            reason: format!(
                "{} has no column {name:?} (its columns: {})",
                R::NAME,
                R::names().join(", ")
            ),
        })
}

/// The values of column `name` over `records`, in order: how a figure reads a record's series by
/// the schema's name (so a figure, a table and a log message cannot disagree on what a column
/// holds). Identity: `column::<R>(rs, c.name)?[n] == rs[n].row().as_ref()[i]` for the `i`-th
/// column `c`.
///
/// # Errors
/// As [`find_column`].
pub fn column<R: Record>(records: &[R], name: &str) -> Result<Vec<f64>> {
    let (i, _) = find_column::<R>(name)?;
    Ok(records.iter().map(|r| r.row().as_ref()[i]).collect())
}

/// Checks a row's length for [`Record::from_row`].
pub(crate) fn check_len<R: Record>(row: &[f64]) -> Result<()> {
    if row.len() == R::COLUMNS.len() {
        Ok(())
    } else {
        Err(Error::WrongLength {
            what: R::NAME,
            expected: R::COLUMNS.len(),
            got: row.len(),
        })
    }
}

/// A 0/1 flag column of a row, for [`Record::from_row`].
pub(crate) fn flag<R: Record>(row: &[f64], i: usize) -> Result<bool> {
    match row[i] {
        0.0 => Ok(false),
        1.0 => Ok(true),
        x => Err(Error::InvalidArgument {
            reason: format!("{}: {} flag {x} is not 0 or 1", R::NAME, R::COLUMNS[i].name),
        }),
    }
}

/// A non-negative whole-number column of a row, for [`Record::from_row`].
pub(crate) fn count<R: Record>(row: &[f64], i: usize) -> Result<usize> {
    let x = row[i];
    if x.is_finite() && x >= 0.0 && x.fract() == 0.0 && x < 2f64.powi(53) {
        Ok(x as usize)
    } else {
        Err(Error::InvalidArgument {
            reason: format!(
                "{}: {} {x} is not a whole number",
                R::NAME,
                R::COLUMNS[i].name
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Two {
        a: f64,
        v: [f64; 2],
    }

    impl Record for Two {
        const NAME: &'static str = "two";
        const COLUMNS: &'static [Column] =
            &[col("a", "m", "a"), col("vx", "1", "v"), col("vy", "1", "v")];
        type Row = [f64; 3];
        fn row(&self) -> [f64; 3] {
            [self.a, self.v[0], self.v[1]]
        }
        fn from_row(row: &[f64]) -> Result<Self> {
            check_len::<Self>(row)?;
            Ok(Self {
                a: row[0],
                v: [row[1], row[2]],
            })
        }
    }

    #[test]
    fn columns_are_read_by_the_schemas_name() {
        let rs = [
            Two {
                a: 1.0,
                v: [2.0, 3.0],
            },
            Two {
                a: 4.0,
                v: [5.0, 6.0],
            },
        ];
        assert_eq!(column(&rs, "vy").unwrap(), [3.0, 6.0]);
        assert_eq!(column(&rs, "a").unwrap(), [1.0, 4.0]);
        assert_eq!(find_column::<Two>("vx").unwrap(), (1, col("vx", "1", "v")));
        let e = column(&rs, "vz").unwrap_err().to_string();
        assert!(
            e.contains("two has no column \"vz\"") && e.contains("a, vx, vy"),
            "{e}"
        );
    }

    #[test]
    fn fields_group_consecutive_columns() {
        assert_eq!(Two::names(), ["a", "vx", "vy"]);
        assert_eq!(Two::fields(), [("a", "m", 0..1), ("v", "1", 1..3)]);
        let t = Two::from_row(
            &Two {
                a: 1.0,
                v: [2.0, 3.0],
            }
            .row(),
        )
        .unwrap();
        assert_eq!((t.a, t.v), (1.0, [2.0, 3.0]));
        assert!(matches!(
            Two::from_row(&[1.0]),
            Err(Error::WrongLength {
                expected: 3,
                got: 1,
                ..
            })
        ));
        assert!(flag::<Two>(&[0.5, 0.0, 0.0], 0).is_err());
        assert!(flag::<Two>(&[1.0, 0.0, 0.0], 0).unwrap());
        assert!(count::<Two>(&[2.5, 0.0, 0.0], 0).is_err());
        assert_eq!(count::<Two>(&[7.0, 0.0, 0.0], 0).unwrap(), 7);
    }
}
