//! Memory and disk budgets: a run's memory need, estimated from its size before anything is
//! allocated, against what the machine has available, refused with a message that names both
//! and the escape (`--max-memory`); and its files' size against the free space where they go.

/// Bytes the machine can give a new run without swapping: Linux's `MemAvailable` (from
/// `/proc/meminfo`), or less when the process's cgroup (a container's limit) allows less
/// ([`cgroup_headroom`]); `None` where neither can be read (another OS), and then no check is
/// made.
#[must_use]
pub fn available() -> Option<u64> {
    available_and_source().map(|(bytes, _)| bytes)
}

/// [`available`] and whether the cgroup's limit is what binds (`true`: a container's limit).
fn available_and_source() -> Option<(u64, bool)> {
    let machine = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
            let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            kib.checked_mul(1024)
        });
    let cgroup = std::fs::read_to_string("/proc/self/cgroup")
        .ok()
        .and_then(|c| cgroup_headroom(std::path::Path::new("/sys/fs/cgroup"), &c));
    match (machine, cgroup) {
        (Some(m), Some(c)) if c < m => Some((c, true)),
        (Some(m), _) => Some((m, false)),
        (None, c) => c.map(|c| (c, true)),
    }
}

/// Bytes the process's cgroup still allows: over the cgroup and its ancestors up to `root`
/// (the cgroup file system's mount), the least of `limit − usage` (v2: `memory.max` and
/// `memory.current`; v1: the memory controller's `memory.limit_in_bytes` and
/// `memory.usage_in_bytes`, a limit ≥ 2⁶² meaning none). `self_cgroup` is
/// `/proc/self/cgroup`. `None` when no level sets a limit or the files are not there.
#[must_use]
pub fn cgroup_headroom(root: &std::path::Path, self_cgroup: &str) -> Option<u64> {
    let read = |p: std::path::PathBuf| -> Option<u64> {
        std::fs::read_to_string(p).ok()?.trim().parse().ok()
    };
    // (the controller's mount, the cgroup's path in it, limit file, usage file)
    let mut views = Vec::new();
    for line in self_cgroup.lines() {
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next(), parts.next(), parts.next());
        let (Some(controllers), Some(path)) = (controllers, path) else {
            continue;
        };
        let path = path.trim_start_matches('/');
        if controllers.is_empty() {
            views.push((root.to_path_buf(), path, "memory.max", "memory.current"));
        } else if controllers.split(',').any(|c| c == "memory") {
            let base = root.join("memory");
            views.push((base, path, "memory.limit_in_bytes", "memory.usage_in_bytes"));
        }
    }
    let mut best: Option<u64> = None;
    for (base, path, limit_file, usage_file) in views {
        // A namespaced view may mount the cgroup itself at `base`: then its path is not there.
        let leaf = base.join(path);
        let mut dir = if leaf.is_dir() { leaf } else { base.clone() };
        loop {
            if let Some(limit) = read(dir.join(limit_file)).filter(|&l| l < 1 << 62) {
                let used = read(dir.join(usage_file)).unwrap_or(0);
                let room = limit.saturating_sub(used);
                best = Some(best.map_or(room, |b| b.min(room)));
            }
            if dir == base || !dir.pop() || !dir.starts_with(&base) {
                break;
            }
        }
    }
    best
}

/// Checks that `count` records of `bytes_each` bytes (`what`: "a track run's records") fit in
/// `limit` bytes when given (a user's `--max-memory`), else in 80 % of the available memory.
/// The error names the estimate, the limit, and the escape.
pub fn check(what: &str, count: u128, bytes_each: u128, limit: Option<u64>) -> Result<(), String> {
    check_with(what, count, bytes_each, limit, "--max-memory")
}

/// [`check`] with the escape named `option`: a command-line flag (`--max-memory`, offered as
/// `--max-memory GIB`) or a keyword argument (`max_memory`, offered as `max_memory=GIB`).
pub fn check_with(
    what: &str,
    count: u128,
    bytes_each: u128,
    limit: Option<u64>,
    option: &str,
) -> Result<(), String> {
    let (limit, limit_name) = match limit {
        Some(l) => (u128::from(l), format!("the {option} limit")),
        None => match available_and_source() {
            Some((a, container)) => (
                u128::from(a) / 5 * 4,
                if container {
                    "80 % of the memory this process's cgroup (container) still allows".to_string()
                } else {
                    "80 % of this machine's available memory".to_string()
                },
            ),
            None => return Ok(()),
        },
    };
    let escape = if option.starts_with("--") {
        format!("{option} GIB")
    } else {
        format!("{option}=GIB")
    };
    check_against_with(what, count, bytes_each, limit, &limit_name, &escape)
}

/// [`check`] against `limit` bytes, described as `limit_name`.
pub fn check_against(
    what: &str,
    count: u128,
    bytes_each: u128,
    limit: u128,
    limit_name: &str,
) -> Result<(), String> {
    check_against_with(
        what,
        count,
        bytes_each,
        limit,
        limit_name,
        "--max-memory GIB",
    )
}

fn check_against_with(
    what: &str,
    count: u128,
    bytes_each: u128,
    limit: u128,
    limit_name: &str,
    escape: &str,
) -> Result<(), String> {
    let need = count.saturating_mul(bytes_each);
    if need > limit {
        Err(format!(
            "{what}: {count} × {bytes_each} B ≈ {} exceeds {limit_name} ({}); make the run smaller, or pass {escape} to allow more",
            gib(need),
            gib(limit)
        ))
    } else {
        Ok(())
    }
}

/// Checks a plan's [`Estimate`](hd2_core::budget::Estimate): its memory against `limit` (as
/// [`check_with`], the escape named `option`) and, when `out` is given, the files it writes
/// against the free space there ([`check_disk`]). The one budget check of every frontend.
pub fn check_estimate(
    estimate: &hd2_core::budget::Estimate,
    limit: Option<u64>,
    option: &str,
    out: Option<&std::path::Path>,
) -> Result<(), String> {
    let (m, f) = (&estimate.memory, &estimate.files);
    check_with(
        &format!("{} (count × bytes held each)", m.what),
        m.count,
        m.each,
        limit,
        option,
    )?;
    match out {
        Some(dir) if f.each > 0 => check_disk(
            &format!("{} (count × bytes written each)", f.what),
            f.count,
            f.each,
            dir,
        ),
        _ => Ok(()),
    }
}

/// `--max-memory` in GiB as bytes (a positive, finite number).
pub fn limit_from_gib(gib: Option<f64>) -> Result<Option<u64>, String> {
    limit_from_gib_named(gib, "--max-memory")
}

/// [`limit_from_gib`] for the option (flag or keyword argument) named `option`.
pub fn limit_from_gib_named(gib: Option<f64>, option: &str) -> Result<Option<u64>, String> {
    match gib {
        None => Ok(None),
        Some(g) if g.is_finite() && g > 0.0 => {
            Ok(Some((g * f64::from(1u32 << 30)).min(u64::MAX as f64) as u64))
        }
        Some(g) => Err(format!(
            "{option} must be a positive number of GiB, got {}",
            hd2_core::Num(g)
        )),
    }
}

/// Bytes an unprivileged process may still write on the file system that holds `dir`, or
/// would hold it once created (its nearest existing ancestor; a relative path from the working
/// folder); `statvfs`: available blocks × fragment size. `None` where that cannot be asked.
#[must_use]
pub fn disk_available(dir: &std::path::Path) -> Option<u64> {
    let cwd = std::path::Path::new(".");
    let existing = dir
        .ancestors()
        .find(|p| p.as_os_str().is_empty() || p.exists())
        .map(|p| if p.as_os_str().is_empty() { cwd } else { p })?;
    let st = rustix::fs::statvfs(existing).ok()?;
    st.f_bavail.checked_mul(st.f_frsize)
}

/// Checks that files of `count` records × `bytes_each` bytes (`what`: "the track logs") fit in
/// the free space of the file system holding `dir`; no check where that is unknown. The error
/// names the estimate, the free space and the folder.
pub fn check_disk(
    what: &str,
    count: u128,
    bytes_each: u128,
    dir: &std::path::Path,
) -> Result<(), String> {
    let Some(free) = disk_available(dir) else {
        return Ok(());
    };
    let need = count.saturating_mul(bytes_each);
    if need > u128::from(free) {
        Err(format!(
            "{what}: {count} × {bytes_each} B ≈ {} exceeds the {} free on the disk of {}; make the run smaller or write it elsewhere (--out)",
            gib(need),
            gib(u128::from(free)),
            dir.display()
        ))
    } else {
        Ok(())
    }
}

/// GiB with two decimals, or with two significant digits below a hundredth of a GiB (where
/// "0.00 GiB" says nothing); always in GiB, the unit of `--max-memory`.
fn gib(bytes: u128) -> String {
    let g = bytes as f64 / f64::from(1u32 << 30);
    if g >= 0.01 || g == 0.0 {
        format!("{g:.2} GiB")
    } else {
        let decimals = (2.0 - g.log10().floor()) as usize - 1;
        format!("{g:.decimals$} GiB")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 24: a container's limit (cgroup v2 or v1) bounds what a run may take; the
    /// tightest level on the way to the root binds; no limit is `None`.
    #[test]
    fn a_cgroup_limit_bounds_the_budget() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path();
        let put = |rel: &str, file: &str, text: &str| {
            let dir = root.join(rel);
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join(file), text).unwrap();
        };
        // v2: the parent allows 4 GiB (1 used), the leaf is unlimited: 3 GiB left.
        put("user.slice", "memory.max", "4294967296\n");
        put("user.slice", "memory.current", "1073741824\n");
        put("user.slice/run", "memory.max", "max\n");
        put("user.slice/run", "memory.current", "536870912\n");
        assert_eq!(cgroup_headroom(root, "0::/user.slice/run\n"), Some(3 << 30));
        // No limit anywhere.
        assert_eq!(cgroup_headroom(root, "0::/elsewhere\n"), None);
        // v1: the memory controller, an unlimited value (2^63 rounded to a page) ignored.
        put("memory/box", "memory.limit_in_bytes", "2147483648");
        put("memory/box", "memory.usage_in_bytes", "1073741824");
        put("memory", "memory.limit_in_bytes", "9223372036854771712");
        let v1 = "4:memory:/box\n1:cpu:/\n0::/\n";
        assert_eq!(cgroup_headroom(root, v1), Some(1 << 30));
        // A namespaced v1 view: the path is not under the mount, the mount is the cgroup.
        put("memory", "memory.limit_in_bytes", "1610612736");
        put("memory", "memory.usage_in_bytes", "536870912");
        assert_eq!(cgroup_headroom(root, "4:memory:/not/here\n"), Some(1 << 30));
        // Over the limit: no room, not an underflow.
        put("memory/box", "memory.usage_in_bytes", "4294967296");
        assert_eq!(cgroup_headroom(root, v1), Some(0));
        assert_eq!(cgroup_headroom(root, "garbage"), None);
    }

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
        let e = check_with("x", 100_000_000, 460, Some(1 << 30), "max_memory").unwrap_err();
        assert!(
            e.contains("the max_memory limit (1.00 GiB)") && e.contains("pass max_memory=GIB"),
            "{e}"
        );
        assert!(available().is_some_and(|a| a > 0));
        let e = check_against("x", 2000, 1000, 1 << 20, "1 MiB").unwrap_err();
        assert!(e.contains("0.0019 GiB exceeds 1 MiB (0.00098 GiB)"), "{e}");
        assert_eq!(limit_from_gib(Some(2.0)), Ok(Some(2 << 30)));
        assert!(limit_from_gib(Some(-1.0)).is_err() && limit_from_gib(Some(f64::NAN)).is_err());
    }

    #[test]
    fn disk_budget_names_the_folder() {
        let dir = std::env::temp_dir();
        let free = disk_available(&dir).expect("statvfs of the temp folder");
        assert!(free > 0);
        assert!(check_disk("logs", 1, 1, &dir).is_ok());
        let e = check_disk("the track logs", u128::from(free) + 1, 1, &dir).unwrap_err();
        assert!(
            e.contains("the track logs")
                && e.contains(&dir.display().to_string())
                && e.contains("--out"),
            "{e}"
        );
        // A folder not made yet: the free space where it will be.
        assert!(disk_available(&dir.join("not/made/yet")).is_some());
    }
}
