//! Numbers in tables meant for people (the CSV/NPY/JSON files keep full precision): `sig`
//! significant digits, plain decimals from 1e-3 to 1e6 (`-68.336`, not `-6.8336e1`), scientific
//! outside (`3.553e-10`), and an exact zero as `0` (not `0.0000e0`, nor `-0.0000`). In a row or
//! column of values of one quantity, entries below 1e-12 of its largest are rounding noise of
//! a zero and print as `0` ([`human_all`]).

/// `x` with `sig` significant digits (at least 1), as the module says.
#[must_use]
pub fn human(x: f64, sig: usize) -> String {
    let sig = sig.max(1);
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    // The decade after rounding to `sig` digits (9.99996 → 10.000 is in the next one).
    let rounded: f64 = format!("{:.*e}", sig - 1, a).parse().unwrap_or(a);
    let decade = rounded.log10().floor() as i32;
    if (-3..6).contains(&decade) {
        let decimals = (sig as i32 - 1 - decade).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.*e}", sig - 1)
    }
}

/// Every value of `v` by [`human`], entries at most 1e-12 of the largest |value| shown as `0`
/// (rounding noise of a structural zero beside values of the same quantity).
#[must_use]
pub fn human_all(v: &[f64], sig: usize) -> Vec<String> {
    human_all_above(v, sig, 1e-12)
}

/// [`human_all`] with the noise floor `floor` (relative to the largest |value|): finite-difference
/// derivatives (step 1e-5) carry noise near 1e-11 of their scale, so their tables use 1e-9.
#[must_use]
pub fn human_all_above(v: &[f64], sig: usize, floor: f64) -> Vec<String> {
    let top = v
        .iter()
        .filter(|x| x.is_finite())
        .fold(0.0_f64, |m, x| m.max(x.abs()));
    v.iter()
        .map(|&x| {
            if x.is_finite() && x.abs() <= floor * top {
                "0".into()
            } else {
                human(x, sig)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_issues_numbers() {
        assert_eq!(human(3.5527e-10, 4), "3.553e-10");
        assert_eq!(human(0.0, 5), "0");
        assert_eq!(human(-0.0, 5), "0");
        assert_eq!(human(-6.8336e1, 5), "-68.336");
        assert_eq!(human(3.6375, 5), "3.6375");
        assert_eq!(human(0.0023008, 5), "0.0023008");
        assert_eq!(human(0.001, 3), "0.00100");
        assert_eq!(human(0.00099999, 3), "0.00100"); // rounds up into the plain range
        assert_eq!(human(9.99996, 5), "10.000");
        assert_eq!(human(123456.7, 4), "123457");
        assert_eq!(human(1234567.0, 4), "1.235e6");
        assert_eq!(human(f64::INFINITY, 3), "inf");
        assert_eq!(human(f64::NAN, 3), "NaN");
        assert_eq!(human(-2.5e-4, 2), "-2.5e-4");
        assert_eq!(human_all(&[1.0, -4.6e-17, 0.5], 3), ["1.00", "0", "0.500"]);
        assert_eq!(
            human_all(&[1e-20, 2e-20], 2),
            ["1.0e-20", "2.0e-20"],
            "a small quantity is no noise"
        );
        assert_eq!(human_all(&[f64::INFINITY, 1e-300], 2), ["inf", "1.0e-300"]);
        assert_eq!(
            human_all_above(&[-68.336, 7.1e-10, 4.18], 5, 1e-9),
            ["-68.336", "0", "4.1800"]
        );
    }
}
