//! Memory budgets: a run's memory need, estimated from its size before anything is allocated,
//! against what the machine has available, refused with a message that names both and the
//! escape (`--max-memory`).

/// Bytes the machine can give a new run without swapping: Linux's `MemAvailable` (from
/// `/proc/meminfo`); `None` where it cannot be read (another OS), and then no check is made.
#[must_use]
pub fn available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}

/// Checks that `count` records of `bytes_each` bytes (`what`: "a track run's records") fit in
/// `limit` bytes when given (a user's `--max-memory`), else in 80 % of the available memory.
/// The error names the estimate, the limit, and the escape.
pub fn check(what: &str, count: u128, bytes_each: u128, limit: Option<u64>) -> Result<(), String> {
    match limit {
        Some(l) => check_against(
            what,
            count,
            bytes_each,
            u128::from(l),
            "the --max-memory limit",
        ),
        None => match available() {
            Some(a) => check_against(
                what,
                count,
                bytes_each,
                u128::from(a) / 5 * 4,
                "80 % of this machine's available memory",
            ),
            None => Ok(()),
        },
    }
}

/// [`check`] against `limit` bytes, described as `limit_name`.
pub fn check_against(
    what: &str,
    count: u128,
    bytes_each: u128,
    limit: u128,
    limit_name: &str,
) -> Result<(), String> {
    let need = count.saturating_mul(bytes_each);
    if need > limit {
        Err(format!(
            "{what}: {count} × {bytes_each} B ≈ {} exceeds {limit_name} ({}); make the run smaller, or pass --max-memory GIB to allow more",
            gib(need),
            gib(limit)
        ))
    } else {
        Ok(())
    }
}

/// `--max-memory` in GiB as bytes (a positive, finite number).
pub fn limit_from_gib(gib: Option<f64>) -> Result<Option<u64>, String> {
    match gib {
        None => Ok(None),
        Some(g) if g.is_finite() && g > 0.0 => {
            Ok(Some((g * f64::from(1u32 << 30)).min(u64::MAX as f64) as u64))
        }
        Some(g) => Err(format!(
            "--max-memory must be a positive number of GiB, got {g}"
        )),
    }
}

fn gib(bytes: u128) -> String {
    format!("{:.2} GiB", bytes as f64 / f64::from(1u32 << 30))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets() {
        let gb = 1u128 << 30;
        assert!(check_against("x", 1000, 1000, gb, "1 GiB").is_ok());
        let e =
            check_against("a track run's records", 100_000_000, 460, gb, "the limit").unwrap_err();
        assert!(
            e.contains("42.84 GiB") && e.contains("1.00 GiB") && e.contains("--max-memory"),
            "{e}"
        );
        assert!(check("x", 100_000_000, 460, Some(50 << 30)).is_ok());
        assert!(check("x", 100_000_000, 460, Some(1 << 30)).is_err());
        assert!(available().is_some_and(|a| a > 0));
        assert_eq!(limit_from_gib(Some(2.0)), Ok(Some(2 << 30)));
        assert!(limit_from_gib(Some(-1.0)).is_err() && limit_from_gib(Some(f64::NAN)).is_err());
    }
}
