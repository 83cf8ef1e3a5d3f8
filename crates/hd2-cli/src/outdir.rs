//! An output folder that holds exactly one run's files, and never anything a run did not write.
//!
//! Each run records the files it writes in `.hd2-run` inside the folder: a header with the
//! run's start (on the file system's clock), one `pending` line per file as it is about to be
//! written, and, when the run ends, one `done` line per file with its identity (size, device,
//! inode, modification time). The next run into the same folder removes a listed file only if it
//! is still the file that run wrote: a `done` file with the same identity, or a temporary of a
//! `pending` file (`<name>.partial`, `.<name>.XXXXXX.partial`: every output is written under one
//! and renamed) of a run that was killed, a plain file modified since that run started. It says
//! on stderr what it removes. A listed file that is anything else — replaced or edited since, a
//! link, a hard-linked file, a `pending` name at its final place (the killed run never recorded
//! it, so it may be the user's), a name from a manifest that records no identities (an older
//! hd2, or a hand-written list) — is never removed: the run refuses to start (exit 2) and says
//! which file is in the way. A file already at an output's name that no previous run here wrote
//! is never overwritten either.
//!
//! The manifest itself is never followed (a link at `.hd2-run` is refused) and is replaced by a
//! rename, never rewritten in place; the folder is locked for the length of a run, so two runs
//! into one folder cannot remove each other's files. The final line of a run names every file it
//! wrote.

use std::fs::File;
use std::path::{Path, PathBuf};

use anyhow::Context;
use hd2_io::files::{Entry, Identity, entry};

use crate::BadArgument;

/// The list of the last run's files, inside the output folder.
pub const MANIFEST: &str = ".hd2-run";

/// First word of the manifest's header (format 2: with identities).
const HEADER: &str = "hd2-run 2";

/// The largest manifest read (a run lists a few dozen names).
const MANIFEST_LIMIT: u64 = 1 << 20;

/// A run's output folder.
pub struct OutDir {
    dir: PathBuf,
    /// The subcommand writing the run (`track`, `workspace`, …), recorded in the manifest.
    command: &'static str,
    files: Vec<String>,
    /// The run's start, nanoseconds since the epoch on the file system's clock.
    started_ns: i128,
    /// The folder's lock, held for the length of the run.
    _lock: File,
}

/// One file a previous run listed.
enum Listed {
    /// Written and closed, with what it was then.
    Done(String, Identity),
    /// About to be written when that run ended (it was killed, or failed first).
    Pending(String),
    /// A name without an identity (a manifest from an older hd2, or written by hand).
    Bare(String),
}

/// A previous run's manifest: its start, the subcommand that wrote it (absent in manifests of
/// an older hd2), and its files.
struct Manifest {
    started: Option<i128>,
    command: Option<String>,
    listed: Vec<Listed>,
}

fn parse_manifest(text: &str) -> Manifest {
    let mut lines = text.lines();
    let (started, command) = match lines.clone().next() {
        Some(h) if h.starts_with(HEADER) => {
            lines.next();
            let mut words = h[HEADER.len()..].split_whitespace();
            (
                words.next().and_then(|w| w.parse::<i128>().ok()),
                words.next().map(str::to_string),
            )
        }
        _ => (None, None),
    };
    let mut out = Vec::new();
    for line in lines {
        let f: Vec<&str> = line.split('\t').collect();
        let identity = |f: &[&str]| -> Option<Identity> {
            Some(Identity {
                size: f.first()?.parse().ok()?,
                dev: f.get(1)?.parse().ok()?,
                ino: f.get(2)?.parse().ok()?,
                mtime_ns: f.get(3)?.parse().ok()?,
            })
        };
        match f.as_slice() {
            ["done", name, rest @ ..] if started.is_some() && is_plain_name(name) => {
                match identity(rest) {
                    Some(id) => out.push(Listed::Done((*name).to_string(), id)),
                    None => out.push(Listed::Bare((*name).to_string())),
                }
            }
            ["pending", name] if started.is_some() && is_plain_name(name) => {
                out.push(Listed::Pending((*name).to_string()));
            }
            [name] if is_plain_name(name) => out.push(Listed::Bare((*name).to_string())),
            _ => {}
        }
    }
    Manifest {
        started,
        command,
        listed: out,
    }
}

impl OutDir {
    /// Creates `dir` if needed, locks it, removes the files of the previous run recorded there
    /// (only those that are still that run's; anything else in the way is refused with exit 2),
    /// and starts this run's list for the subcommand `command`. A previous run of *another*
    /// subcommand is removed only with `force` (else exit 2, naming its files): `hd2 servo
    /// --out out/track` does not silently delete a tracking run.
    pub fn open(dir: &Path, command: &'static str, force: bool) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let lock = hd2_io::files::lock_dir(dir).map_err(|e| {
            if e.kind() == std::io::ErrorKind::WouldBlock {
                anyhow::Error::new(BadArgument(format!(
                    "another hd2 run is writing into {}; wait for it, or choose another --out",
                    dir.display()
                )))
            } else {
                anyhow::Error::new(e).context(format!("locking {}", dir.display()))
            }
        })?;
        let manifest = dir.join(MANIFEST);
        let text = match hd2_io::files::read_regular_text(
            &manifest,
            MANIFEST_LIMIT,
            false,
            "run manifest",
        ) {
            Ok(t) => Some(t),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => {
                return Err(BadArgument(format!(
                    "{e} (hd2 reads its run manifest only as a plain file; remove it, or choose \
                     another --out)"
                ))
                .into());
            }
        };
        if let Some(text) = text {
            remove_previous(dir, &text, command, force)?;
        }
        let mut out = Self {
            dir: dir.to_path_buf(),
            command,
            files: Vec::new(),
            started_ns: 0,
            _lock: lock,
        };
        // The start on the file system's clock: the new manifest's own modification time.
        out.write_manifest(false)?;
        if let Entry::Plain(id) = entry(&manifest)? {
            out.started_ns = id.mtime_ns;
        }
        out.write_manifest(false)?;
        Ok(out)
    }

    /// Rewrites the manifest (a fresh temporary renamed over it): `pending` lines, or with
    /// `finished` a `done` line with the identity of every file that exists as a plain file.
    fn write_manifest(&self, finished: bool) -> anyhow::Result<()> {
        let mut text = format!("{HEADER} {} {}\n", self.started_ns, self.command);
        for name in &self.files {
            match entry(&self.dir.join(name)) {
                Ok(Entry::Plain(id)) if finished => text.push_str(&format!(
                    "done\t{name}\t{}\t{}\t{}\t{}\n",
                    id.size, id.dev, id.ino, id.mtime_ns
                )),
                _ => text.push_str(&format!("pending\t{name}\n")),
            }
        }
        let path = self.dir.join(MANIFEST);
        hd2_io::table::atomic_write(&path, text.as_bytes())
            .with_context(|| format!("recording this run's files in {}", path.display()))
    }

    /// The path of output file `name`, recorded (before it is written) as this run's. Refuses
    /// (exit 2) when something that no previous run here wrote is already at that name.
    pub fn file(&mut self, name: &str) -> anyhow::Result<PathBuf> {
        debug_assert!(is_plain_name(name), "{name}");
        let path = self.dir.join(name);
        if !self.files.iter().any(|f| f == name) {
            if entry(&path)? != Entry::Absent {
                return Err(BadArgument(format!(
                    "{} exists and is not a file of an earlier hd2 run in this folder; hd2 does \
                     not overwrite it (move it away, or choose another --out)",
                    path.display()
                ))
                .into());
            }
            self.files.push(name.to_string());
            self.write_manifest(false)?;
        }
        Ok(path)
    }

    /// Writes a figure as `<stem>.svg` and `<stem>.png`.
    pub fn figure(&mut self, stem: &str, fig: &crate::plot::Figure) -> anyhow::Result<()> {
        let svg = self.file(&format!("{stem}.svg"))?;
        self.file(&format!("{stem}.png"))?;
        crate::plot::save(&svg, fig).with_context(|| format!("writing {}", svg.display()))?;
        Ok(())
    }

    /// `wrote <dir>/: a, b, c` — every file of this run, in the order they were recorded.
    pub fn wrote_line(&self) -> String {
        format!(
            "wrote {}/: {}",
            self.dir.display().to_string().trim_end_matches('/'),
            self.files.join(", ")
        )
    }
}

impl Drop for OutDir {
    /// Records the identity of every file the run wrote, so that the next run can tell it from
    /// a file put there since.
    fn drop(&mut self) {
        let _ = self.write_manifest(true);
    }
}

/// The temporaries a run writes for output `name` (`<name>.partial`: a log; `.<name>.XXXXXX.partial`:
/// a table or figure) that are in `dir`.
fn temporaries(dir: &Path, name: &str) -> Vec<PathBuf> {
    let mut out = vec![dir.join(format!("{name}.partial"))];
    let prefix = format!(".{name}.");
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let f = e.file_name();
            let f = f.to_string_lossy();
            if f.ends_with(".partial") && f.starts_with(&prefix) {
                out.push(e.path());
            }
        }
    }
    out
}

/// Removes what the previous run's manifest lists and that is still that run's; refuses (exit 2,
/// removing nothing) when a listed file is anything else.
fn remove_previous(dir: &Path, text: &str, command: &str, force: bool) -> anyhow::Result<()> {
    let Manifest {
        started,
        command: previous,
        listed,
    } = parse_manifest(text);
    let mut remove: Vec<PathBuf> = Vec::new();
    let mut refuse: Vec<String> = Vec::new();
    // A killed run's file or temporary: a plain file modified since that run started.
    let since_start =
        |e: &Entry| matches!((e, started), (Entry::Plain(id), Some(t)) if id.mtime_ns >= t);
    for l in &listed {
        let name = match l {
            Listed::Done(n, _) | Listed::Pending(n) | Listed::Bare(n) => n,
        };
        // A `pending` name at its final place is never proven the run's: every output is
        // written under a temporary and renamed, so the killed run had not recorded it, and a
        // file there may as well be the user's (a crafted or stale manifest's start time
        // proves nothing about it). Only its temporaries are removed.
        let still_ours = |e: &Entry| match l {
            Listed::Done(_, id) => *e == Entry::Plain(*id),
            Listed::Pending(_) | Listed::Bare(_) => false,
        };
        let path = dir.join(name);
        let e = entry(&path)?;
        if e != Entry::Absent {
            if still_ours(&e) {
                remove.push(path);
            } else {
                let why = match (l, e) {
                    (Listed::Bare(_), _) => "listed without a record of what was written (a manifest of an older hd2, or not hd2's)".to_string(),
                    (Listed::Pending(_), Entry::Plain(_)) => "listed as being written when the previous run stopped: hd2 cannot tell a file there from one of yours".to_string(),
                    (_, Entry::Other(kind)) => format!("now {kind}"),
                    _ => "changed since that run wrote it".to_string(),
                };
                refuse.push(format!("{} ({why})", path.display()));
            }
        }
        for t in temporaries(dir, name) {
            if since_start(&entry(&t)?) {
                remove.push(t);
            }
        }
    }
    if !refuse.is_empty() {
        return Err(BadArgument(format!(
            "{} lists files that are no longer the previous run's, and hd2 removes only what a run \
             wrote: {}. Move them away (or remove {}), or choose another --out",
            dir.join(MANIFEST).display(),
            refuse.join("; "),
            MANIFEST
        ))
        .into());
    }
    if !remove.is_empty() {
        let names: Vec<String> = remove
            .iter()
            .map(|p| {
                p.file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        if let Some(previous) = previous.filter(|p| p != command && !force) {
            return Err(BadArgument(format!(
                "{} holds a `hd2 {previous}` run ({}); this `hd2 {command}` run would remove \
                 those files. Choose another --out, or pass --force to replace them",
                dir.display(),
                names.join(", ")
            ))
            .into());
        }
        eprintln!(
            "hd2: removing the previous run's files in {}: {}",
            dir.display(),
            names.join(", ")
        );
    }
    for path in remove {
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(e)
                    .with_context(|| format!("removing {} of the previous run", path.display()));
            }
        }
    }
    Ok(())
}

/// A file name directly inside the folder (no separator, not `.`/`..`, not the manifest).
fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && name != "."
        && name != ".."
        && name != MANIFEST
        && !name.contains(['/', '\\'])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(r: anyhow::Result<OutDir>) -> String {
        let e = r.err().expect("refused");
        assert!(e.chain().any(|c| c.is::<BadArgument>()), "exit 2: {e:#}");
        format!("{e:#}")
    }

    #[test]
    fn a_rerun_removes_the_previous_runs_files_only() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        std::fs::write(dir.join("mine.txt"), "a user's file").unwrap();
        let mut out = OutDir::open(dir, "track", false).unwrap();
        for name in ["track.mcap", "track_paper.mcap"] {
            std::fs::write(out.file(name).unwrap(), "x").unwrap();
        }
        drop(out);
        let mut out = OutDir::open(dir, "track", false).unwrap();
        assert!(!dir.join("track_paper.mcap").exists() && !dir.join("track.mcap").exists());
        std::fs::write(out.file("track.mcap").unwrap(), "y").unwrap();
        assert_eq!(
            out.wrote_line(),
            format!("wrote {}/: track.mcap", dir.display())
        );
        assert!(dir.join("mine.txt").exists());
        drop(out);
        // A manifest naming files outside the folder is ignored for those names; a bare name
        // (no record of what was written: a hand-made or an older manifest) is never removed —
        // the run refuses instead (issue 25: such a list deleted user data).
        std::fs::write(dir.join(MANIFEST), "../outside\n/etc/passwd\ntrack.mcap\n").unwrap();
        let e = refused(OutDir::open(dir, "track", false));
        assert!(e.contains("track.mcap") && !e.contains("passwd"), "{e}");
        assert!(dir.join("track.mcap").exists() && dir.join("mine.txt").exists());
        std::fs::remove_file(dir.join(MANIFEST)).unwrap();
        std::fs::remove_file(dir.join("track.mcap")).unwrap();
        // A killed run's temporaries of its files go too (a streamed table is written as
        // `.<name>.XXXXXX.partial`), and a user's look-alike of another name stays.
        let mut out = OutDir::open(dir, "track", false).unwrap();
        out.file("workspace.csv").unwrap();
        for f in [
            ".workspace.csv.a1B2c3.partial",
            "workspace.csv.partial",
            ".mine.txt.x.partial",
        ] {
            std::fs::write(dir.join(f), "half").unwrap();
        }
        drop(out);
        OutDir::open(dir, "track", false).unwrap();
        assert!(!dir.join(".workspace.csv.a1B2c3.partial").exists());
        assert!(!dir.join("workspace.csv.partial").exists());
        assert!(dir.join(".mine.txt.x.partial").exists());
    }

    #[test]
    fn a_crafted_manifest_deletes_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        std::fs::write(dir.join(MANIFEST), "notes.txt\n").unwrap();
        let e = refused(OutDir::open(dir, "track", false));
        assert!(e.contains("notes.txt"), "{e}");
        assert_eq!(
            std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
            "mine"
        );
        // Even in the current format, a `pending` name of a file older than the run is kept.
        std::fs::write(
            dir.join(MANIFEST),
            format!("{HEADER} {}\npending\tnotes.txt\n", i128::MAX),
        )
        .unwrap();
        refused(OutDir::open(dir, "track", false));
        assert!(dir.join("notes.txt").exists());
        // Nor one newer than the start a crafted (or stale) manifest claims: a `pending` name
        // at its final place is never the run's to remove (found while writing the `manifest`
        // fuzz target's property: a start of `0` made every file look written since).
        for started in [0, i128::MIN] {
            std::fs::write(
                dir.join(MANIFEST),
                format!("{HEADER} {started} track\npending\tnotes.txt\n"),
            )
            .unwrap();
            let e = refused(OutDir::open(dir, "track", false));
            assert!(
                e.contains("notes.txt") && e.contains("being written"),
                "{e}"
            );
            assert_eq!(
                std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
                "mine"
            );
        }
        // Its temporaries, hd2's own names, are removed.
        std::fs::remove_file(dir.join("notes.txt")).unwrap();
        std::fs::write(dir.join("notes.txt.partial"), "half").unwrap();
        std::fs::write(
            dir.join(MANIFEST),
            format!("{HEADER} 0 track\npending\tnotes.txt\n"),
        )
        .unwrap();
        drop(OutDir::open(dir, "track", false).unwrap());
        assert!(!dir.join("notes.txt.partial").exists());
    }

    #[test]
    fn a_file_saved_over_an_output_is_kept() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let mut out = OutDir::open(dir, "track", false).unwrap();
        std::fs::write(out.file("summary.json").unwrap(), "{}").unwrap();
        drop(out);
        // The user saves their own file under the output's name after the run.
        std::fs::remove_file(dir.join("summary.json")).unwrap();
        std::fs::write(dir.join("summary.json"), "my edited notes").unwrap();
        let e = refused(OutDir::open(dir, "track", false));
        assert!(e.contains("summary.json") && e.contains("changed"), "{e}");
        assert_eq!(
            std::fs::read_to_string(dir.join("summary.json")).unwrap(),
            "my edited notes"
        );
    }

    #[test]
    fn links_are_never_followed_nor_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let (dir, victim) = (tmp.path().join("out"), tmp.path().join("v.txt"));
        std::fs::create_dir(&dir).unwrap();
        std::fs::write(&victim, "keep").unwrap();
        // A link at the manifest: refused, its target untouched.
        std::os::unix::fs::symlink(&victim, dir.join(MANIFEST)).unwrap();
        let e = refused(OutDir::open(&dir, "track", false));
        assert!(e.contains("symbolic link"), "{e}");
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        std::fs::remove_file(dir.join(MANIFEST)).unwrap();
        // A hard link planted at a listed output: refused, kept.
        let mut out = OutDir::open(&dir, "track", false).unwrap();
        std::fs::write(out.file("track.mcap").unwrap(), "log").unwrap();
        drop(out);
        std::fs::remove_file(dir.join("track.mcap")).unwrap();
        std::fs::hard_link(&victim, dir.join("track.mcap")).unwrap();
        refused(OutDir::open(&dir, "track", false));
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
        std::fs::remove_file(dir.join("track.mcap")).unwrap();
        // A first run never overwrites a file (or link) already at an output's name.
        std::fs::remove_file(dir.join(MANIFEST)).unwrap();
        std::os::unix::fs::symlink(&victim, dir.join("track.mcap")).unwrap();
        let mut out = OutDir::open(&dir, "track", false).unwrap();
        let e = out.file("track.mcap").unwrap_err();
        assert!(e.chain().any(|c| c.is::<BadArgument>()), "{e:#}");
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
    }

    #[test]
    fn two_runs_never_share_a_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let first = OutDir::open(tmp.path(), "track", false).unwrap();
        let e = refused(OutDir::open(tmp.path(), "track", false));
        assert!(e.contains("another hd2 run"), "{e}");
        drop(first);
        assert!(OutDir::open(tmp.path(), "track", false).is_ok());
    }

    #[test]
    fn another_subcommands_run_is_replaced_only_with_force() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let mut out = OutDir::open(dir, "workspace", false).unwrap();
        std::fs::write(out.file("workspace.csv").unwrap(), "x").unwrap();
        drop(out);
        let e = refused(OutDir::open(dir, "servo", false));
        assert!(
            e.contains("holds a `hd2 workspace` run (workspace.csv)")
                && e.contains("`hd2 servo`")
                && e.contains("--force"),
            "{e}"
        );
        assert!(dir.join("workspace.csv").exists(), "nothing removed");
        // The same subcommand replaces its own run; --force replaces another's.
        drop(OutDir::open(dir, "workspace", false).unwrap());
        let mut out = OutDir::open(dir, "workspace", false).unwrap();
        std::fs::write(out.file("workspace.csv").unwrap(), "y").unwrap();
        drop(out);
        drop(OutDir::open(dir, "servo", true).unwrap());
        assert!(!dir.join("workspace.csv").exists());
        // An empty previous run (nothing left to remove) is no obstacle.
        drop(OutDir::open(dir, "track", false).unwrap());
    }
}
