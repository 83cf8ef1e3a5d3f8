//! The one comparator for golden files, shared by the Rust suite (`crates/hd2-cli/tests/golden.rs`)
//! and the Python suite (`tests/python/test_golden.py`, through the `hd2-golden` binary).
//!
//! Goldens record *behaviour*, not arithmetic. Every field of a golden file is judged by the first
//! rule of `tests/golden/policy.toml` whose `file` and `field` globs match it:
//!
//! | kind | passes when | for |
//! |---|---|---|
//! | `exact` | equal (numbers as `f64`, strings character for character) | counts, classes, names, flags |
//! | `relative` | `|got − want| ≤ rtol · max(|got|, |want|) + atol` | physical magnitudes |
//! | `floor` | `|got| ≤ bound` (whatever the golden holds) | quantities that are zero in exact arithmetic |
//! | `prose` | the text between numbers is equal; numbers compare by `relative`, and two numbers both below `mask` are equal | verdicts, `info` text |
//! | `ignore` | always | wall time, rates of the machine |
//!
//! A floor is never an equality: a change that makes a closure residual smaller passes, one that
//! makes it larger than its bound fails. [`Mode::Exact`] (`HD2_GOLDEN_EXACT=1`) compares every
//! field that is not ignored bit for bit, for refactors meant to change nothing.
//!
//! Field names: a JSON value's path joins object keys with `.` and writes array indices as `[i]`
//! (`admissible.final_tracking_error`, `arms[0].jacobian[3][1]`); a CSV cell's field is its column
//! header; a text file is the one field `text`. Globs know one wildcard, `*`, which matches any
//! run of characters (dots and brackets included).

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::Value;

/// How fields are compared: by the policy's rules, or bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Each field by the first matching rule of the policy.
    Policy,
    /// Every field that the policy does not `ignore`, bit for bit (pure refactors).
    Exact,
}

impl Mode {
    /// `Exact` when the environment variable `HD2_GOLDEN_EXACT` is set (to anything but `0`).
    pub fn from_env() -> Self {
        match std::env::var("HD2_GOLDEN_EXACT") {
            Ok(v) if v != "0" && !v.is_empty() => Mode::Exact,
            _ => Mode::Policy,
        }
    }
}

/// One rule's comparison.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Check {
    /// Equal values.
    Exact,
    /// `|got − want| ≤ rtol · max(|got|, |want|) + atol`.
    Relative {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance, in the field's unit.
        #[serde(default)]
        atol: f64,
    },
    /// `|got| ≤ bound`: the value is zero in exact arithmetic.
    Floor {
        /// The largest magnitude accepted.
        bound: f64,
    },
    /// Text with numbers in it: numbers by `relative(rtol)`, equal when both are below `mask`.
    Prose {
        /// Relative tolerance of the numbers in the text.
        rtol: f64,
        /// Numbers whose magnitudes are both at most this are rounding noise, hence equal.
        mask: f64,
    },
    /// Not compared (machine-dependent values).
    Ignore,
}

/// One rule of the policy: which fields of which files, and how they compare.
#[derive(Clone, Debug, Deserialize)]
pub struct Rule {
    /// Globs on `case/file` (e.g. `track/summary.json`, `*`).
    #[serde(default = "any")]
    pub files: Vec<String>,
    /// Globs on the field name.
    pub fields: Vec<String>,
    /// Why the rule is what it is (documentation only; required so that no rule is unexplained).
    pub why: String,
    /// The comparison.
    #[serde(flatten)]
    pub check: Check,
}

fn any() -> Vec<String> {
    vec!["*".into()]
}

/// The parsed `policy.toml`: rules in order, first match wins.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Policy {
    /// The rules; the last should match every field (`fields = ["*"]`).
    pub rule: Vec<Rule>,
}

/// One field that differs from its golden value.
#[derive(Clone, Debug, PartialEq)]
pub struct Difference {
    /// `case/file` and field, e.g. `track/summary.json: admissible.steps`.
    pub field: String,
    /// What differs and by how much.
    pub message: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

/// `tests/golden` of this repository.
pub fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/golden")
}

/// `*` matches any run of characters; everything else matches itself.
pub fn glob(pattern: &str, text: &str) -> bool {
    let (p, t) = (pattern.as_bytes(), text.as_bytes());
    let (mut pi, mut ti, mut star, mut mark) = (0, 0, None, 0);
    while ti < t.len() {
        if pi < p.len() && p[pi] == b'*' {
            star = Some(pi);
            mark = ti;
            pi += 1;
        } else if pi < p.len() && p[pi] == t[ti] {
            pi += 1;
            ti += 1;
        } else if let Some(s) = star {
            pi = s + 1;
            mark += 1;
            ti = mark;
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == b'*')
}

impl Policy {
    /// Parses a policy from TOML text; every rule's tolerances must be finite and non-negative.
    pub fn parse(text: &str) -> Result<Self, String> {
        let p: Policy = toml::from_str(text).map_err(|e| format!("policy.toml: {e}"))?;
        for (i, r) in p.rule.iter().enumerate() {
            let ok = match r.check {
                Check::Relative { rtol, atol } => rtol >= 0.0 && atol >= 0.0 && rtol.is_finite(),
                Check::Floor { bound } => bound >= 0.0 && bound.is_finite(),
                Check::Prose { rtol, mask } => rtol >= 0.0 && mask >= 0.0,
                Check::Exact | Check::Ignore => true,
            };
            if !ok {
                return Err(format!(
                    "policy.toml: rule {} has a negative or non-finite tolerance",
                    i + 1
                ));
            }
        }
        Ok(p)
    }

    /// Reads `tests/golden/policy.toml` of this repository.
    pub fn load() -> Result<Self, String> {
        let path = golden_dir().join("policy.toml");
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text)
    }

    /// The check of the first rule matching `file` (`case/file`) and `field`.
    pub fn check_for(&self, file: &str, field: &str) -> Result<&Check, String> {
        self.rule
            .iter()
            .find(|r| {
                r.files.iter().any(|g| glob(g, file)) && r.fields.iter().any(|g| glob(g, field))
            })
            .map(|r| &r.check)
            .ok_or_else(|| format!("{file}: {field}: no rule of policy.toml matches this field"))
    }

    /// Compares one output file with its golden text; `file` is `case/name.ext` and picks the
    /// format by its extension (`.json`, `.csv`, anything else is text).
    pub fn compare(&self, file: &str, got: &str, want: &str, mode: Mode) -> Vec<Difference> {
        let mut c = Comparer {
            policy: self,
            file,
            mode,
            out: Vec::new(),
        };
        if file.ends_with(".json") {
            match (
                serde_json::from_str::<Value>(got),
                serde_json::from_str::<Value>(want),
            ) {
                (Ok(g), Ok(w)) => c.json("", &g, &w),
                (Err(e), _) => c.push("", format!("output is not JSON: {e}")),
                (_, Err(e)) => c.push("", format!("golden is not JSON: {e}")),
            }
        } else if file.ends_with(".csv") {
            c.csv(got, want);
        } else {
            c.scalar(
                "text",
                &Value::String(got.into()),
                &Value::String(want.into()),
            );
        }
        c.out
    }
}

struct Comparer<'a> {
    policy: &'a Policy,
    file: &'a str,
    mode: Mode,
    out: Vec<Difference>,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// Splits text into the runs between numbers and the numbers themselves.
fn tokens(s: &str) -> (Vec<&str>, Vec<f64>) {
    let b = s.as_bytes();
    let (mut texts, mut nums, mut start, mut i) = (Vec::new(), Vec::new(), 0, 0);
    while i < b.len() {
        let sign = (b[i] == b'-' || b[i] == b'+') && i + 1 < b.len() && b[i + 1].is_ascii_digit();
        let prev_alnum =
            i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.');
        if (b[i].is_ascii_digit() || sign) && !prev_alnum {
            let mut j = i + usize::from(sign);
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
                j += 1;
            }
            // An exponent only when digits follow it.
            if j + 1 < b.len() && (b[j] == b'e' || b[j] == b'E') {
                let mut k = j + 1;
                if k < b.len() && (b[k] == b'-' || b[k] == b'+') {
                    k += 1;
                }
                if k < b.len() && b[k].is_ascii_digit() {
                    while k < b.len() && b[k].is_ascii_digit() {
                        k += 1;
                    }
                    j = k;
                }
            }
            // A trailing '.' is punctuation, not part of the number.
            let end = if b[j - 1] == b'.' { j - 1 } else { j };
            if let Ok(x) = s[i..end].parse::<f64>() {
                texts.push(&s[start..i]);
                nums.push(x);
                start = end;
                i = end;
                continue;
            }
        }
        i += 1;
    }
    texts.push(&s[start..]);
    (texts, nums)
}

fn within(g: f64, w: f64, rtol: f64, atol: f64) -> bool {
    g == w || (g.is_nan() && w.is_nan()) || (g - w).abs() <= rtol * g.abs().max(w.abs()) + atol
}

fn is_nan_or_null(v: &Value) -> bool {
    match v {
        Value::Null => true,
        Value::String(s) => s.parse::<f64>().is_ok_and(f64::is_nan),
        _ => false,
    }
}

fn show(x: f64) -> String {
    format!("{x:e}")
}

impl Comparer<'_> {
    fn push(&mut self, field: &str, message: String) {
        self.out.push(Difference {
            field: format!("{}: {field}", self.file),
            message,
        });
    }

    fn check(&mut self, field: &str) -> Option<Check> {
        match self.policy.check_for(self.file, field) {
            Ok(Check::Ignore) => None,
            Ok(_) if self.mode == Mode::Exact => Some(Check::Exact),
            Ok(c) => Some(c.clone()),
            Err(e) => {
                self.out.push(Difference {
                    field: format!("{}: {field}", self.file),
                    message: e,
                });
                None
            }
        }
    }

    fn json(&mut self, path: &str, g: &Value, w: &Value) {
        match (g, w) {
            (Value::Array(ga), Value::Array(wa)) => {
                if ga.len() != wa.len() {
                    if self.check(path).is_some() {
                        self.push(path, format!("length {} != golden {}", ga.len(), wa.len()));
                    }
                    return;
                }
                for (i, (gi, wi)) in ga.iter().zip(wa).enumerate() {
                    self.json(&format!("{path}[{i}]"), gi, wi);
                }
            }
            (Value::Object(go), Value::Object(wo)) => {
                for (k, wv) in wo {
                    let p = join(path, k);
                    match go.get(k) {
                        Some(gv) => self.json(&p, gv, wv),
                        None => {
                            if self.check(&p).is_some() {
                                self.push(&p, "missing from the output".into());
                            }
                        }
                    }
                }
                for k in go.keys().filter(|k| !wo.contains_key(*k)) {
                    let p = join(path, k);
                    if self.check(&p).is_some() {
                        self.push(&p, "not in the golden file".into());
                    }
                }
            }
            _ => self.scalar(path, g, w),
        }
    }

    fn scalar(&mut self, field: &str, g: &Value, w: &Value) {
        let Some(check) = self.check(field) else {
            return;
        };
        let num = |v: &Value| v.as_f64();
        match (&check, g, w) {
            // No value on either side (an unreachable pose's residual is NaN, JSON's null).
            (Check::Floor { .. }, _, _) if g == w && num(g).is_none() && is_nan_or_null(g) => {}
            (Check::Floor { bound }, _, _) => match num(g) {
                Some(x) if x.abs() <= *bound => {
                    if let Some(y) = num(w).filter(|y| y.abs() > *bound) {
                        self.push(
                            field,
                            format!(
                                "the golden value {} is above its floor {}",
                                show(y),
                                show(*bound)
                            ),
                        );
                    }
                }
                Some(x) => self.push(
                    field,
                    format!(
                        "|{}| is above its floor {} (golden {})",
                        show(x),
                        show(*bound),
                        w
                    ),
                ),
                None => self.push(
                    field,
                    format!("{g} is not a number (floor {})", show(*bound)),
                ),
            },
            (_, Value::Number(_), Value::Number(_)) => {
                let (x, y) = (num(g).unwrap_or(f64::NAN), num(w).unwrap_or(f64::NAN));
                let ok = match check {
                    Check::Exact => x.to_bits() == y.to_bits(),
                    Check::Relative { rtol, atol } => within(x, y, rtol, atol),
                    Check::Prose { rtol, mask } => {
                        within(x, y, rtol, 0.0) || (x.abs() <= mask && y.abs() <= mask)
                    }
                    Check::Floor { .. } | Check::Ignore => true,
                };
                if !ok {
                    let rel = (x - y).abs() / x.abs().max(y.abs());
                    self.push(
                        field,
                        format!("{} != golden {} (relative {:.1e})", show(x), show(y), rel),
                    );
                }
            }
            (Check::Prose { rtol, mask }, Value::String(gs), Value::String(ws)) => {
                let ((gt, gn), (wt, wn)) = (tokens(gs), tokens(ws));
                let same = gt == wt
                    && gn.len() == wn.len()
                    && gn.iter().zip(&wn).all(|(&x, &y)| {
                        within(x, y, *rtol, 0.0) || (x.abs() <= *mask && y.abs() <= *mask)
                    });
                if !same {
                    self.push(
                        field,
                        format!("text differs:\n--- got\n{gs}\n--- golden\n{ws}"),
                    );
                }
            }
            _ => {
                if g != w {
                    self.push(field, format!("{g} != golden {w}"));
                }
            }
        }
    }

    fn csv(&mut self, got: &str, want: &str) {
        let (g, w): (Vec<&str>, Vec<&str>) = (got.lines().collect(), want.lines().collect());
        if g.first() != w.first() {
            self.push(
                "header",
                format!("{:?} != golden {:?}", g.first(), w.first()),
            );
            return;
        }
        if g.len() != w.len() {
            self.push("rows", format!("{} lines != golden {}", g.len(), w.len()));
            return;
        }
        let header: Vec<&str> = w
            .first()
            .map(|h| h.split(',').collect())
            .unwrap_or_default();
        for (i, (gl, wl)) in g.iter().zip(&w).enumerate().skip(1) {
            let (gc, wc): (Vec<&str>, Vec<&str>) =
                (gl.split(',').collect(), wl.split(',').collect());
            if gc.len() != wc.len() || gc.len() != header.len() {
                self.push(
                    &format!("line {}", i + 1),
                    format!("{} cells != golden {}", gc.len(), wc.len()),
                );
                continue;
            }
            for ((a, b), col) in gc.iter().zip(&wc).zip(&header) {
                let cell = |s: &str| match s.parse::<f64>() {
                    Ok(x) => serde_json::Number::from_f64(x)
                        .map(Value::Number)
                        // Non-finite cells in one spelling (`nan`, `NaN` → "NaN").
                        .unwrap_or_else(|| Value::String(x.to_string())),
                    Err(_) => Value::String(s.to_string()),
                };
                let before = self.out.len();
                self.scalar(col, &cell(a), &cell(b));
                for d in &mut self.out[before..] {
                    d.field = format!("{} (line {})", d.field, i + 1);
                }
            }
        }
    }
}

/// Every numeric field whose value moved between two versions of a file, with the change: what
/// `HD2_BLESS=1` prints before it records new goldens.
pub fn moved(file: &str, old: &str, new: &str) -> Vec<Difference> {
    let everything = Policy {
        rule: vec![Rule {
            files: any(),
            fields: any(),
            why: String::new(),
            check: Check::Exact,
        }],
    };
    everything.compare(file, new, old, Mode::Exact)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(rules: &str) -> Policy {
        Policy::parse(rules).unwrap()
    }

    /// How many fields of `got` differ from `want` under `p`.
    fn n(p: &Policy, file: &str, got: &str, want: &str) -> usize {
        p.compare(file, got, want, Mode::Policy).len()
    }

    const P: &str = r#"
        [[rule]]
        fields = ["*wall_time_s"]
        kind = "ignore"
        why = "machine"
        [[rule]]
        files = ["t/s.*"]
        fields = ["*.residual", "residual"]
        kind = "floor"
        bound = 1e-12
        why = "zero in exact arithmetic"
        [[rule]]
        fields = ["*verdict", "text"]
        kind = "prose"
        rtol = 1e-9
        mask = 1e-9
        why = "prose"
        [[rule]]
        fields = ["*steps", "class"]
        kind = "exact"
        why = "counts"
        [[rule]]
        fields = ["*"]
        kind = "relative"
        rtol = 1e-9
        atol = 1e-12
        why = "physical"
    "#;

    #[test]
    fn glob_matches_any_run() {
        assert!(glob("*", ""));
        assert!(glob("*.x", "a.b[3].x"));
        assert!(glob("a*c", "abbbc"));
        assert!(!glob("a*c", "abbbd"));
        assert!(glob("arms[*].q[*]", "arms[1].q[5]"));
        assert!(!glob("x", "xy"));
    }

    #[test]
    fn a_smaller_residual_passes_and_a_larger_one_fails() {
        let p = policy(P);
        let want = r#"{"a": {"residual": 7.9e-15, "steps": 3, "len": 0.2}}"#;
        assert!(
            p.compare(
                "t/s.json",
                r#"{"a": {"residual": 8.9e-16, "steps": 3, "len": 0.2}}"#,
                want,
                Mode::Policy
            )
            .is_empty()
        );
        let d = p.compare(
            "t/s.json",
            r#"{"a": {"residual": 2e-12, "steps": 3, "len": 0.2}}"#,
            want,
            Mode::Policy,
        );
        assert_eq!(d.len(), 1, "{d:?}");
        assert!(d[0].message.contains("above its floor"), "{d:?}");
        // The exact mode is bit identity: the improvement is a difference there.
        assert_eq!(
            p.compare(
                "t/s.json",
                r#"{"a": {"residual": 8.9e-16, "steps": 3, "len": 0.2}}"#,
                want,
                Mode::Exact
            )
            .len(),
            1
        );
    }

    #[test]
    fn a_physical_change_of_a_millionth_fails() {
        let p = policy(P);
        let want = r#"{"a": {"len": 0.215, "steps": 3}}"#;
        assert!(
            p.compare(
                "t/s.json",
                r#"{"a": {"len": 0.21500000000001, "steps": 3}}"#,
                want,
                Mode::Policy
            )
            .is_empty()
        );
        assert_eq!(
            p.compare(
                "t/s.json",
                r#"{"a": {"len": 0.215001, "steps": 3}}"#,
                want,
                Mode::Policy
            )
            .len(),
            1
        );
        assert_eq!(
            p.compare(
                "t/s.json",
                r#"{"a": {"len": 0.215, "steps": 4}}"#,
                want,
                Mode::Policy
            )
            .len(),
            1
        );
    }

    #[test]
    fn structure_must_match() {
        let p = policy(P);
        let d = p.compare(
            "t/s.json",
            r#"{"a": [1, 2], "b": 1}"#,
            r#"{"a": [1, 2, 3], "c": 1}"#,
            Mode::Policy,
        );
        assert_eq!(d.len(), 3, "{d:?}");
        // Ignored fields may come and go.
        assert!(
            p.compare("t/s.json", r#"{"wall_time_s": 1}"#, r#"{}"#, Mode::Policy)
                .is_empty()
        );
    }

    #[test]
    fn prose_masks_noise_numbers_but_not_physical_ones() {
        let p = policy(P);
        let w =
            r#"{"verdict": "closed (mismatch ≤ 2.7e-14 m) and 171.9 mm apart; class regular."}"#;
        let g =
            r#"{"verdict": "closed (mismatch ≤ 3.1e-15 m) and 171.9 mm apart; class regular."}"#;
        assert!(n(&p, "t/s.json", g, w) == 0);
        let g2 =
            r#"{"verdict": "closed (mismatch ≤ 3.1e-15 m) and 171.8 mm apart; class regular."}"#;
        assert_eq!(n(&p, "t/s.json", g2, w), 1);
        let g3 =
            r#"{"verdict": "closed (mismatch ≤ 3.1e-15 m) and 171.9 mm apart; class serial."}"#;
        assert_eq!(n(&p, "t/s.json", g3, w), 1);
        assert!(
            n(
                &p,
                "i/stdout.txt",
                "q1 A.q2 x 1.5e-16\n",
                "q1 A.q2 x 3e-17\n"
            ) == 0
        );
        assert_eq!(
            n(
                &p,
                "i/stdout.txt",
                "q1 A.q2 x 1.5e-6\n",
                "q1 A.q2 x 3e-17\n"
            ),
            1
        );
        // Names with digits are text, not numbers.
        assert_eq!(tokens("A.q1 row5 x2 -0.5e-3.").1, vec![-0.5e-3]);
    }

    #[test]
    fn csv_cells_use_their_column_rules() {
        let p = policy(P);
        let want = "x,residual,class\n0.5,1e-15,regular\nnan,2e-16,serial\n0,nan,none\n";
        assert!(
            n(
                &p,
                "t/s.csv",
                "x,residual,class\n0.5,1e-17,regular\nNaN,0,serial\n0,nan,none\n",
                want
            ) == 0
        );
        assert_eq!(
            n(
                &p,
                "t/s.csv",
                "x,residual,class\n0.5,1e-15,regular\nnan,2e-16,idle\n0,nan,none\n",
                want
            ),
            1
        );
        assert_eq!(
            n(
                &p,
                "t/s.csv",
                "x,residual,klass\n0.5,1e-15,regular\nnan,2e-16,serial\n0,nan,none\n",
                want
            ),
            1
        );
        assert_eq!(
            n(&p, "t/s.csv", "x,residual,class\n0.5,1e-15,regular\n", want),
            1
        );
        // A residual where the golden has none (or none where it had one) is a difference.
        let w2 = "x,residual,class\n0.5,nan,regular\n";
        assert_eq!(
            n(&p, "t/s.csv", "x,residual,class\n0.5,1e-16,regular\n", w2),
            0,
            "the floor judges got alone"
        );
        assert_eq!(
            n(&p, "t/s.csv", w2, "x,residual,class\n0.5,1e-16,regular\n"),
            1
        );
    }

    #[test]
    fn an_unmatched_field_is_a_difference_and_bad_rules_are_refused() {
        let p = policy("[[rule]]\nfields=[\"a\"]\nkind=\"exact\"\nwhy=\"\"\n");
        assert_eq!(
            p.compare("t/s.json", r#"{"b": 1}"#, r#"{"b": 1}"#, Mode::Policy)
                .len(),
            1
        );
        assert!(
            Policy::parse("[[rule]]\nfields=[\"a\"]\nkind=\"floor\"\nbound=-1\nwhy=\"\"\n")
                .is_err()
        );
        assert!(Policy::parse("[[rule]]\nfields=[\"a\"]\nkind=\"close\"\nwhy=\"\"\n").is_err());
    }

    #[test]
    fn moved_lists_every_change() {
        let m = moved(
            "t/s.json",
            r#"{"a": 1.0, "b": 2.0}"#,
            r#"{"a": 1.0, "b": 2.5}"#,
        );
        assert_eq!(m.len(), 1);
        assert!(
            m[0].field.ends_with("b") && m[0].message.contains("2.5e0"),
            "{m:?}"
        );
    }
}
