//! Output directories (`--out DIR`) that are all-or-nothing. Used by `reproduce`, `plan`,
//! `run` and `demo`.
//!
//! The rules:
//!
//! * `DIR` must be a directory or not exist: a file (or a broken symbolic link) there is
//!   refused, with or without `--force`.
//! * A directory is written into only when it is empty or holds an earlier output of the same
//!   command and nothing else (flexstage marks what it writes with a [`MARKER`] file naming the
//!   command and the files). Anything else — a directory flexstage did not write, the output of
//!   another command, or an earlier output with files added — is refused unless `--force` is
//!   given, which replaces the directory's contents: everything that was in it is deleted.
//! * The checks ([`OutputDir::check`]) run before any expensive work; they are repeated just
//!   before the results are moved into place.
//! * Files are written into a hidden pending directory beside `DIR` (`.DIR.partial-PID-N`) and
//!   appear only when all are complete. The pending directory then replaces `DIR` as a whole:
//!   the old `DIR` is moved aside (`.DIR.old-PID-N`), the pending directory renamed to `DIR`,
//!   and the old one deleted, so no file of an earlier run survives next to new ones. If the
//!   rename fails, the old `DIR` is put back.
//! * On every error (a refusal, a failure while the files are written, a failed rename) the
//!   pending directory is removed ([`PendingOutput`] removes it when dropped uncommitted) and `DIR`
//!   is left as it was. Only a killed process leaves its pending directory behind.
//! * Every I/O error names the path it concerns.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

/// The marker file flexstage writes into each output directory: the first line is
/// `flexstage COMMAND`, then the name of every file of the output, one a line.
pub const MARKER: &str = ".flexstage-output";

/// Why an output directory cannot be used or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputDirError {
    /// The path exists and is not a directory.
    #[error(
        "{path} is {what}, not a directory: --out needs a directory (a new one, an empty one, \
         or an earlier output of this command), and --force does not replace a file; choose \
         another path"
    )]
    NotADirectory {
        /// The path given.
        path: PathBuf,
        /// What is there ("a file", "a broken symbolic link", …).
        what: &'static str,
    },
    /// The directory is not empty and is not (only) an earlier output of this command.
    #[error(
        "refusing to write into {path}: it is not empty and {why}; choose a new or empty \
         directory, or use --force to replace its contents (everything in it is deleted)"
    )]
    Occupied {
        /// The path given.
        path: PathBuf,
        /// What is in it, e.g. "flexstage did not write it (it holds notes.txt)".
        why: String,
    },
    /// The directory cannot be replaced even with `--force`.
    #[error("refusing to write into {path}: {why}; choose another directory")]
    Unsafe {
        /// The path given.
        path: PathBuf,
        /// Why it cannot be replaced.
        why: &'static str,
    },
    /// An I/O operation failed.
    #[error("cannot {action}: {source}")]
    Io {
        /// What failed, with the paths involved.
        action: String,
        /// The I/O error.
        source: io::Error,
    },
    /// The new output could not be moved into place, nor the previous one moved back.
    #[error(
        "cannot move the new output {pending} to {path} ({source}), nor the previous output \
         back from {aside} ({restore}): the previous output is in {aside}, the new one in \
         {pending}"
    )]
    RestoreFailed {
        /// The path given.
        path: PathBuf,
        /// Where the new output is.
        pending: PathBuf,
        /// Where the previous output is.
        aside: PathBuf,
        /// Why the new output could not be moved into place.
        source: io::Error,
        /// Why the previous output could not be moved back.
        restore: io::Error,
    },
    /// The new output is in place but the previous one, moved aside, could not be deleted.
    #[error(
        "the new output is in {path}, but the previous one, moved aside to {aside}, could not \
         be deleted ({source}); delete {aside} by hand"
    )]
    LeftAside {
        /// The path given.
        path: PathBuf,
        /// Where the previous output is.
        aside: PathBuf,
        /// Why it could not be deleted.
        source: io::Error,
    },
}

fn io_err(action: String) -> impl FnOnce(io::Error) -> OutputDirError {
    move |source| OutputDirError::Io { action, source }
}

/// What is at the output path.
enum Existing {
    /// Nothing: the directory is created.
    Nothing,
    /// A directory that may be replaced.
    Directory,
}

/// A checked `--out` directory of one command (see the module docs for the rules).
#[derive(Debug, Clone)]
pub struct OutputDir {
    /// The path as given (shown in messages).
    path: PathBuf,
    /// The path operated on: `path`, or its resolution when it is a symbolic link or ends in
    /// `.`/`..`.
    real: PathBuf,
    command: &'static str,
    force: bool,
}

/// Distinguishes the pending and aside directories of one process.
static SEQUENCE: AtomicU32 = AtomicU32::new(0);

impl OutputDir {
    /// Checks that `command` (e.g. `"plan"`) may write its output into `path`: refuses a file,
    /// and a non-empty directory that is not an earlier output of `command` unless `force`.
    /// Writes nothing.
    pub fn check(path: &Path, command: &'static str, force: bool) -> Result<Self, OutputDirError> {
        let is_link = fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
        let real = if (is_link || path.file_name().is_none()) && path.exists() {
            fs::canonicalize(path).map_err(io_err(format!(
                "resolve the output path {}",
                path.display()
            )))?
        } else {
            path.to_path_buf()
        };
        let out = Self {
            path: path.to_path_buf(),
            real,
            command,
            force,
        };
        out.vet()?;
        Ok(out)
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn parent(&self) -> &Path {
        self.real
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."))
    }

    /// A hidden sibling of the output directory: `.NAME.KIND-PID-N`.
    fn sibling(&self, kind: &str) -> PathBuf {
        let name = self
            .real
            .file_name()
            .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
        let n = SEQUENCE.fetch_add(1, Ordering::Relaxed);
        self.parent()
            .join(format!(".{name}.{kind}-{}-{n}", std::process::id()))
    }

    /// Applies the rules to what is at the path now.
    fn vet(&self) -> Result<Existing, OutputDirError> {
        let Some(meta) = self.existing_metadata()? else {
            return Ok(Existing::Nothing);
        };
        if !meta.is_dir() {
            return Err(OutputDirError::NotADirectory {
                path: self.path.clone(),
                what: if meta.is_file() {
                    "a file"
                } else {
                    "neither a file nor a directory"
                },
            });
        }
        self.refuse_irreplaceable()?;
        let entries = self.entries()?;
        if entries.is_empty() || self.force {
            return Ok(Existing::Directory);
        }
        match self.occupant(entries)? {
            None => Ok(Existing::Directory),
            Some(why) => Err(OutputDirError::Occupied {
                path: self.path.clone(),
                why,
            }),
        }
    }

    /// What is at the path, a symbolic link followed; `None` when nothing is (and the path
    /// names a directory that can be created).
    fn existing_metadata(&self) -> Result<Option<fs::Metadata>, OutputDirError> {
        let path = &self.path;
        let meta = match fs::symlink_metadata(&self.real) {
            Ok(m) => m,
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                if self.real.file_name().is_none() {
                    return Err(OutputDirError::Unsafe {
                        path: path.clone(),
                        why: "it does not name a directory",
                    });
                }
                return Ok(None);
            }
            Err(e) if e.kind() == io::ErrorKind::NotADirectory => {
                return Err(io_err(format!(
                    "create output directory {} (a parent of it is a file)",
                    path.display()
                ))(e));
            }
            Err(e) => return Err(io_err(format!("inspect {}", path.display()))(e)),
        };
        if !meta.file_type().is_symlink() {
            return Ok(Some(meta));
        }
        match fs::metadata(&self.real) {
            Ok(m) => Ok(Some(m)),
            Err(_) => Err(OutputDirError::NotADirectory {
                path: path.clone(),
                what: "a broken symbolic link",
            }),
        }
    }

    /// Refuses a directory that even `--force` does not replace: the root directory, and one
    /// that is or contains the current directory.
    fn refuse_irreplaceable(&self) -> Result<(), OutputDirError> {
        let canonical = fs::canonicalize(&self.real).ok();
        if canonical.as_deref().is_some_and(|c| c.parent().is_none()) {
            return Err(OutputDirError::Unsafe {
                path: self.path.clone(),
                why: "it is the root directory",
            });
        }
        if let (Some(c), Ok(cwd)) = (&canonical, std::env::current_dir())
            && fs::canonicalize(cwd).is_ok_and(|cwd| cwd.starts_with(c))
        {
            return Err(OutputDirError::Unsafe {
                path: self.path.clone(),
                why: "it is or contains the current directory, which replacing it would delete",
            });
        }
        Ok(())
    }

    /// The names in the existing directory, sorted.
    fn entries(&self) -> Result<Vec<String>, OutputDirError> {
        let mut entries: Vec<String> = fs::read_dir(&self.real)
            .and_then(|rd| {
                rd.map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
                    .collect()
            })
            .map_err(io_err(format!(
                "read the directory {}",
                self.path.display()
            )))?;
        entries.sort();
        Ok(entries)
    }

    /// Why the non-empty directory holding `entries` may not be replaced without `--force`, or
    /// `None` when it holds an earlier output of this command and nothing else.
    fn occupant(&self, entries: Vec<String>) -> Result<Option<String>, OutputDirError> {
        if !entries.iter().any(|e| e == MARKER) {
            return Ok(Some(format!(
                "flexstage did not write it (it holds {})",
                listing(&entries)
            )));
        }
        let text = fs::read_to_string(self.real.join(MARKER))
            .map_err(io_err(format!("read {}", self.path.join(MARKER).display())))?;
        let mut lines = text.lines();
        let previous = match lines.next().map(str::trim) {
            Some(first) if !first.is_empty() => first,
            _ => "an unknown flexstage command",
        };
        let listed: Vec<&str> = lines.collect();
        let extra: Vec<String> = entries
            .into_iter()
            .filter(|e| e != MARKER && !listed.contains(&e.as_str()))
            .collect();
        Ok(if previous != format!("flexstage {}", self.command) {
            Some(format!(
                "holds the output of `{previous}`, not of `flexstage {}`",
                self.command
            ))
        } else if !extra.is_empty() {
            Some(format!(
                "besides the output of `{previous}` it holds files flexstage did not write ({})",
                listing(&extra)
            ))
        } else {
            None
        })
    }

    /// Creates a fresh, empty pending directory beside the output directory (creating the
    /// parent directories if needed; those are removed again, if still empty, when the
    /// pending directory is dropped uncommitted).
    pub fn begin(&self) -> Result<PendingOutput, OutputDirError> {
        let parent = self.parent();
        let created_parent = parent
            .ancestors()
            .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
            .last()
            .map(Path::to_path_buf);
        fs::create_dir_all(parent).map_err(io_err(format!(
            "create output directory {} (creating {})",
            self.path.display(),
            parent.display()
        )))?;
        let dir = self.sibling("partial");
        if dir.exists() {
            // Left by a killed process whose id this one reuses.
            fs::remove_dir_all(&dir)
                .map_err(io_err(format!("remove the stale {}", dir.display())))?;
        }
        fs::create_dir(&dir).map_err(io_err(format!(
            "create output directory {} (its pending directory {})",
            self.path.display(),
            dir.display()
        )))?;
        Ok(PendingOutput {
            dir,
            target: self.clone(),
            created_parent,
            committed: false,
        })
    }

    /// Runs `fill` on a fresh pending directory, then replaces the output directory with it;
    /// on any error (of `fill` or of the replacement) the pending directory is removed and the
    /// output directory is left as it was.
    pub fn write<E: From<OutputDirError>>(
        &self,
        fill: impl FnOnce(&Path) -> Result<(), E>,
    ) -> Result<(), E> {
        let pending = self.begin()?;
        fill(pending.path())?;
        pending.commit()?;
        Ok(())
    }
}

/// Up to three names, then how many more.
fn listing(names: &[String]) -> String {
    let shown: Vec<&str> = names.iter().take(3).map(String::as_str).collect();
    if names.len() > 3 {
        format!("{}, and {} more", shown.join(", "), names.len() - 3)
    } else {
        shown.join(", ")
    }
}

/// A pending directory being filled; [`PendingOutput::commit`] puts it in place of the output
/// directory, dropping it uncommitted removes it.
#[derive(Debug)]
pub struct PendingOutput {
    dir: PathBuf,
    target: OutputDir,
    /// The topmost parent directory [`OutputDir::begin`] created, if any.
    created_parent: Option<PathBuf>,
    committed: bool,
}

impl PendingOutput {
    /// The pending directory (write the output's files here).
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The output directory this will become.
    pub fn target(&self) -> &OutputDir {
        &self.target
    }

    /// Creates the file `name` in the pending directory; its write errors name its path.
    pub fn create_file(&self, name: &str) -> Result<OutputFile, OutputDirError> {
        let path = self.dir.join(name);
        let file = File::create(&path).map_err(io_err(format!("create {}", path.display())))?;
        Ok(OutputFile { file, path })
    }

    /// Checks the output path again, writes the [`MARKER`], and replaces the output directory
    /// with the pending directory (see the module docs). On error the pending directory is
    /// removed and the output directory is as it was (or, if even putting it back failed, the
    /// error says where both are).
    pub fn commit(self) -> Result<(), OutputDirError> {
        self.commit_with(|from, to| fs::rename(from, to))
    }

    fn commit_with(
        mut self,
        rename: impl Fn(&Path, &Path) -> io::Result<()>,
    ) -> Result<(), OutputDirError> {
        let existing = self.target.vet()?;
        self.write_marker()?;
        let target = &self.target;
        let real = &target.real;
        match existing {
            Existing::Nothing => {
                rename(&self.dir, real).map_err(io_err(format!(
                    "move the output into place (renaming {} to {})",
                    self.dir.display(),
                    target.path.display()
                )))?;
                self.committed = true;
                Ok(())
            }
            Existing::Directory => {
                if let Ok(m) = fs::metadata(real) {
                    // Keep the directory's permissions; the default ones are fine too.
                    let _ = fs::set_permissions(&self.dir, m.permissions());
                }
                let aside = target.sibling("old");
                rename(real, &aside).map_err(io_err(format!(
                    "move the previous contents of {} aside to {}",
                    target.path.display(),
                    aside.display()
                )))?;
                if let Err(source) = rename(&self.dir, real) {
                    return match rename(&aside, real) {
                        Ok(()) => Err(OutputDirError::Io {
                            action: format!(
                                "move the output into place (renaming {} to {}); the previous \
                                 output is back in place",
                                self.dir.display(),
                                target.path.display()
                            ),
                            source,
                        }),
                        Err(restore) => {
                            // Keep the new output: it is the only copy of the run.
                            self.committed = true;
                            Err(OutputDirError::RestoreFailed {
                                path: target.path.clone(),
                                pending: self.dir.clone(),
                                aside,
                                source,
                                restore,
                            })
                        }
                    };
                }
                self.committed = true;
                fs::remove_dir_all(&aside).map_err(|source| OutputDirError::LeftAside {
                    path: target.path.clone(),
                    aside,
                    source,
                })
            }
        }
    }

    fn write_marker(&self) -> Result<(), OutputDirError> {
        let mut names: Vec<String> = fs::read_dir(&self.dir)
            .and_then(|rd| {
                rd.map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
                    .collect()
            })
            .map_err(io_err(format!("read {}", self.dir.display())))?;
        names.retain(|n| n != MARKER);
        names.sort();
        let mut text = format!("flexstage {}\n", self.target.command);
        for n in names {
            text.push_str(&n);
            text.push('\n');
        }
        let path = self.dir.join(MARKER);
        fs::write(&path, text).map_err(io_err(format!("write {}", path.display())))
    }
}

impl Drop for PendingOutput {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.dir);
            if let Some(top) = &self.created_parent {
                for d in self.target.parent().ancestors() {
                    // Fails, and stops, at a directory that is not empty.
                    if fs::remove_dir(d).is_err() || d == top {
                        break;
                    }
                }
            }
        }
    }
}

/// A file in a pending directory whose I/O errors name its path.
#[derive(Debug)]
pub struct OutputFile {
    file: File,
    path: PathBuf,
}

impl OutputFile {
    fn annotate(&self, e: io::Error) -> io::Error {
        io::Error::new(e.kind(), format!("writing {}: {e}", self.path.display()))
    }
}

impl Write for OutputFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write(buf).map_err(|e| self.annotate(e))
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush().map_err(|e| self.annotate(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh empty directory for one test.
    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "flexstage-output-dir-unit-{}-{name}",
            std::process::id()
        ));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).expect("create scratch dir");
        d
    }

    /// The names in `dir`, sorted.
    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .expect("read dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    fn write_files(out: &OutputDir, files: &[&str]) -> Result<(), OutputDirError> {
        out.write(|dir| {
            for f in files {
                fs::write(dir.join(f), f.as_bytes()).map_err(io_err(format!("write {f}")))?;
            }
            Ok::<(), OutputDirError>(())
        })
    }

    #[test]
    fn a_file_of_a_pending_output_holds_what_was_written_to_it() {
        let root = scratch("pending-file");
        let out = OutputDir::check(&root.join("out"), "run", false).expect("check");
        let pending = out.begin().expect("begin");
        let mut f = pending.create_file("trace.csv").expect("create");
        f.write_all(b"cycle,t_s\n0,0\n").expect("write");
        f.flush().expect("flush");
        drop(f);
        pending.commit().expect("commit");
        let text = fs::read_to_string(root.join("out/trace.csv")).expect("read");
        assert_eq!(text, "cycle,t_s\n0,0\n");
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn a_new_directory_gets_the_files_and_the_marker_and_nothing_is_left_beside_it() {
        let root = scratch("new");
        let out = OutputDir::check(&root.join("out"), "plan", false).expect("check");
        write_files(&out, &["a.csv", "b.json"]).expect("write");
        assert_eq!(names(&root), ["out"]);
        assert_eq!(names(&root.join("out")), [MARKER, "a.csv", "b.json"]);
        let marker = fs::read_to_string(root.join("out").join(MARKER)).expect("marker");
        assert_eq!(marker, "flexstage plan\na.csv\nb.json\n");
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn a_rerun_replaces_the_whole_directory() {
        let root = scratch("rerun");
        let path = root.join("out");
        let out = OutputDir::check(&path, "reproduce", false).expect("check");
        write_files(&out, &["summary.json", "sweep.json"]).expect("first");
        let out = OutputDir::check(&path, "reproduce", false).expect("re-run allowed");
        write_files(&out, &["summary.json"]).expect("second");
        assert_eq!(names(&path), [MARKER, "summary.json"]);
        assert_eq!(names(&root), ["out"]);
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn a_failing_fill_leaves_the_previous_output_and_no_pending_directory() {
        let root = scratch("fill-fails");
        let path = root.join("out");
        let out = OutputDir::check(&path, "plan", false).expect("check");
        write_files(&out, &["old.csv"]).expect("first");
        let before = fs::read_to_string(path.join(MARKER)).expect("marker");
        let err = out
            .write(|dir| {
                fs::write(dir.join("new.csv"), "half").map_err(io_err("write".into()))?;
                Err(OutputDirError::Io {
                    action: "simulate a failure".into(),
                    source: io::Error::other("boom"),
                })
            })
            .expect_err("fill fails");
        assert!(err.to_string().contains("boom"), "{err}");
        assert_eq!(names(&root), ["out"]);
        assert_eq!(names(&path), [MARKER, "old.csv"]);
        assert_eq!(
            fs::read_to_string(path.join(MARKER)).expect("marker"),
            before
        );
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn a_failing_fill_removes_the_parent_directories_it_created() {
        let root = scratch("parents");
        let out = OutputDir::check(&root.join("a/b/out"), "plan", false).expect("check");
        let err = out
            .write(|_| {
                Err(OutputDirError::Io {
                    action: "simulate a failure".into(),
                    source: io::Error::other("boom"),
                })
            })
            .expect_err("fill fails");
        assert!(err.to_string().contains("boom"));
        assert!(names(&root).is_empty(), "{:?}", names(&root));
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn a_failed_rename_into_place_puts_the_previous_output_back() {
        let root = scratch("rollback");
        let path = root.join("out");
        let out = OutputDir::check(&path, "plan", false).expect("check");
        write_files(&out, &["old.csv"]).expect("first");
        let pending = out.begin().expect("begin");
        fs::write(pending.path().join("new.csv"), "new").expect("write");
        let pending_path = pending.path().to_path_buf();
        // The first rename (previous output aside) works, the second (pending into place)
        // fails, the third (previous output back) works.
        let calls = std::cell::Cell::new(0);
        let err = pending
            .commit_with(|from, to| {
                calls.set(calls.get() + 1);
                if calls.get() == 2 {
                    Err(io::Error::other("injected rename failure"))
                } else {
                    fs::rename(from, to)
                }
            })
            .expect_err("commit fails");
        let msg = err.to_string();
        assert!(
            msg.contains("injected rename failure") && msg.contains("back in place"),
            "{msg}"
        );
        assert!(msg.contains(&path.display().to_string()), "{msg}");
        assert_eq!(calls.get(), 3);
        assert!(!pending_path.exists());
        assert_eq!(names(&root), ["out"]);
        assert_eq!(names(&path), [MARKER, "old.csv"]);
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn when_even_the_restore_fails_both_copies_are_kept_and_named() {
        let root = scratch("restore-fails");
        let path = root.join("out");
        let out = OutputDir::check(&path, "plan", false).expect("check");
        write_files(&out, &["old.csv"]).expect("first");
        let pending = out.begin().expect("begin");
        let pending_path = pending.path().to_path_buf();
        let calls = std::cell::Cell::new(0);
        let err = pending
            .commit_with(|from, to| {
                calls.set(calls.get() + 1);
                if calls.get() >= 2 {
                    Err(io::Error::other("injected"))
                } else {
                    fs::rename(from, to)
                }
            })
            .expect_err("commit fails");
        let OutputDirError::RestoreFailed { aside, .. } = &err else {
            panic!("unexpected error {err}");
        };
        assert!(pending_path.is_dir(), "the new output is kept");
        assert!(
            aside.join("old.csv").is_file(),
            "the previous output is kept"
        );
        assert!(err.to_string().contains(&aside.display().to_string()));
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn a_refusal_at_commit_removes_the_pending_directory() {
        let root = scratch("late-refusal");
        let path = root.join("out");
        let out = OutputDir::check(&path, "plan", false).expect("check");
        let pending = out.begin().expect("begin");
        let pending_path = pending.path().to_path_buf();
        // Someone puts a file at the path while the output is being written.
        fs::write(&path, "user's file").expect("write");
        let err = pending.commit().expect_err("refused");
        assert!(matches!(err, OutputDirError::NotADirectory { .. }), "{err}");
        assert!(!pending_path.exists());
        assert_eq!(fs::read_to_string(&path).expect("read"), "user's file");
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn refusals_without_force() {
        let root = scratch("refusals");
        let foreign = root.join("foreign");
        fs::create_dir(&foreign).expect("mkdir");
        fs::write(foreign.join("notes.txt"), "mine").expect("write");
        let err = OutputDir::check(&foreign, "plan", false).expect_err("foreign");
        assert!(err.to_string().contains("notes.txt"), "{err}");
        assert!(err.to_string().contains("--force"), "{err}");

        let other = root.join("other");
        write_files(
            &OutputDir::check(&other, "demo", false).expect("check"),
            &["a"],
        )
        .expect("write");
        let err = OutputDir::check(&other, "plan", false).expect_err("other command");
        assert!(err.to_string().contains("flexstage demo"), "{err}");

        let added = root.join("added");
        write_files(
            &OutputDir::check(&added, "plan", false).expect("check"),
            &["a"],
        )
        .expect("write");
        fs::write(added.join("mine.txt"), "mine").expect("write");
        let err = OutputDir::check(&added, "plan", false).expect_err("added file");
        assert!(err.to_string().contains("mine.txt"), "{err}");

        for dir in [&foreign, &other, &added] {
            let out = OutputDir::check(dir, "plan", true).expect("force");
            write_files(&out, &["new"]).expect("write");
            assert_eq!(names(dir), [MARKER, "new"]);
        }
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn listing_shows_three_names_and_a_count() {
        let v: Vec<String> = ["a", "b", "c", "d", "e"].map(String::from).to_vec();
        assert_eq!(listing(&v), "a, b, c, and 2 more");
        assert_eq!(listing(&v[..2]), "a, b");
        assert_eq!(listing(&v[..3]), "a, b, c", "three names need no count");
        assert_eq!(listing(&v[..4]), "a, b, c, and 1 more");
    }
}
