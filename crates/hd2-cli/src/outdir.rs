//! An output folder that holds exactly one run's files.
//!
//! Each run lists the files it writes, as it writes them, in `.hd2-run` inside the folder. The
//! next run into the same folder first removes every file that list names (and only those:
//! a user's own files in the folder are never touched), so a re-run without `--compare` does
//! not leave the earlier `track_paper.mcap` behind, and a run that was interrupted is cleaned
//! up too. The final line of a run names every file it wrote.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// The list of the last run's files, inside the output folder.
pub const MANIFEST: &str = ".hd2-run";

/// A run's output folder.
pub struct OutDir {
    dir: PathBuf,
    files: Vec<String>,
    manifest: File,
}

impl OutDir {
    /// Creates `dir` if needed, removes the files of the previous run recorded there, and
    /// starts this run's list.
    pub fn open(dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let manifest = dir.join(MANIFEST);
        match std::fs::read_to_string(&manifest) {
            Ok(text) => {
                // Each listed file, and the `.partial` a killed run left for it (a log is
                // written as `<name>.partial` until complete, a table or figure as
                // `.<name>.XXXXXX.partial`).
                let names: Vec<&str> = text.lines().filter(|n| is_plain_name(n)).collect();
                let mut stale: Vec<PathBuf> = Vec::new();
                if let Ok(entries) = std::fs::read_dir(dir) {
                    for e in entries.flatten() {
                        let f = e.file_name();
                        let f = f.to_string_lossy();
                        if f.ends_with(".partial")
                            && names.iter().any(|n| f.starts_with(&format!(".{n}.")))
                        {
                            stale.push(e.path());
                        }
                    }
                }
                for name in names {
                    for path in [dir.join(name), dir.join(format!("{name}.partial"))]
                        .into_iter()
                        .chain(std::mem::take(&mut stale))
                    {
                        match std::fs::remove_file(&path) {
                            Ok(()) => {}
                            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                            Err(e) => {
                                return Err(e).with_context(|| {
                                    format!("removing {} of the previous run", path.display())
                                });
                            }
                        }
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e).with_context(|| format!("reading {}", manifest.display())),
        }
        let manifest = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(&manifest)
            .with_context(|| format!("creating {}", manifest.display()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            files: Vec::new(),
            manifest,
        })
    }

    /// The path of output file `name`, recorded (before it is written) as this run's.
    pub fn file(&mut self, name: &str) -> anyhow::Result<PathBuf> {
        debug_assert!(is_plain_name(name), "{name}");
        if !self.files.iter().any(|f| f == name) {
            writeln!(self.manifest, "{name}")
                .and_then(|()| self.manifest.flush())
                .with_context(|| format!("recording {name} in {}", MANIFEST))?;
            self.files.push(name.to_string());
        }
        Ok(self.dir.join(name))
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

    #[test]
    fn a_rerun_removes_the_previous_runs_files_only() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        std::fs::write(dir.join("mine.txt"), "a user's file").unwrap();
        let mut out = OutDir::open(dir).unwrap();
        for name in ["track.mcap", "track_paper.mcap"] {
            std::fs::write(out.file(name).unwrap(), "x").unwrap();
        }
        drop(out);
        let mut out = OutDir::open(dir).unwrap();
        assert!(!dir.join("track_paper.mcap").exists() && !dir.join("track.mcap").exists());
        std::fs::write(out.file("track.mcap").unwrap(), "y").unwrap();
        assert_eq!(
            out.wrote_line(),
            format!("wrote {}/: track.mcap", dir.display())
        );
        assert!(dir.join("mine.txt").exists());
        // A manifest naming files outside the folder is ignored for those names.
        std::fs::write(dir.join(MANIFEST), "../outside\n/etc/passwd\ntrack.mcap\n").unwrap();
        OutDir::open(dir).unwrap();
        assert!(!dir.join("track.mcap").exists() && dir.join("mine.txt").exists());
        // A killed run's temporaries of its files go too (a streamed table is written as
        // `.<name>.XXXXXX.partial`), and a user's look-alike of another name stays.
        let mut out = OutDir::open(dir).unwrap();
        out.file("workspace.csv").unwrap();
        for f in [
            ".workspace.csv.a1B2c3.partial",
            "workspace.csv.partial",
            ".mine.txt.x.partial",
        ] {
            std::fs::write(dir.join(f), "half").unwrap();
        }
        drop(out);
        OutDir::open(dir).unwrap();
        assert!(!dir.join(".workspace.csv.a1B2c3.partial").exists());
        assert!(!dir.join("workspace.csv.partial").exists());
        assert!(dir.join(".mine.txt.x.partial").exists());
    }
}
