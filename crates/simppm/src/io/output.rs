//! Output files: what every command checks before any work (no output is
//! one of its inputs or another of its outputs, and each can be written),
//! unique temporary files beside each output (written, synced, renamed),
//! and a lock per output so that two live renders never write one file.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A path for comparison: canonical when it exists, else its directory's
/// canonical form joined with its name.
fn identity(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let name = path.file_name()?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    dir.canonicalize().ok().map(|d| d.join(name))
}

/// Whether `a` and `b` name the same file (hard links and symbolic links
/// included where both exist).
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    matches!((identity(a), identity(b)), (Some(x), Some(y)) if x == y)
}

fn output_error(path: &Path, message: String) -> Error {
    Error::Output {
        path: path.to_owned(),
        message,
    }
}

/// Checks, before any work, the files a command will write (`outputs`,
/// each with what it is, e.g. "state") against the files it reads
/// (`inputs`): no output may be an input or another output, name a
/// directory, or lie where a file cannot be created.
pub fn check_outputs(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<()> {
    for (i, &(what, path)) in outputs.iter().enumerate() {
        if path.as_os_str().is_empty() || path.file_name().is_none() {
            return Err(output_error(path, format!("the {what} must name a file")));
        }
        if path.is_dir() {
            return Err(output_error(path, format!("the {what} names a directory")));
        }
        if let Some(&(other, _)) = outputs[..i].iter().find(|o| same_file(path, o.1)) {
            return Err(output_error(
                path,
                format!("the {what} and the {other} would be the same file"),
            ));
        }
        if let Some(&(input, _)) = inputs.iter().find(|x| same_file(path, x.1)) {
            return Err(output_error(
                path,
                format!(
                    "the {what} would overwrite the {input}, an input of this command: choose another path"
                ),
            ));
        }
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            return Err(output_error(
                path,
                format!("the {what}'s directory {} does not exist", dir.display()),
            ));
        }
        // Writable: the same kind of temporary file the write will use.
        let probe = temporary_sibling(path);
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&probe)
        {
            Ok(f) => {
                drop(f);
                let _ = std::fs::remove_file(&probe);
            }
            Err(e) => {
                return Err(output_error(
                    path,
                    format!("cannot write the {what} in {}: {e}", dir.display()),
                ))
            }
        }
    }
    Ok(())
}

/// A temporary name beside `path`, unique to this process and call:
/// `DIR/.NAME.PID-N.tmp`.
pub(crate) fn temporary_sibling(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()))
}

/// Writes `bytes` to `path` atomically: a unique temporary file beside it,
/// synced, then renamed over it (a reader sees the old file or the new one,
/// never a part; a crash leaves at most a stray temporary file).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |f| f.write_all(bytes))
}

/// [`write_atomically`] with the contents written by `write`.
pub(crate) fn write_with(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temporary_sibling(path);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| Error::io(path, e))?;
    let written = write(&mut f).and_then(|()| f.sync_all());
    drop(f);
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    replace(&tmp, path)
}

/// Renames `tmp` over `path` (removing `tmp` if that fails).
pub(crate) fn replace(tmp: &Path, path: &Path) -> Result<()> {
    std::fs::rename(tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(tmp);
        Error::io(path, e)
    })
}

/// Held while a command writes an output: `DIR/.NAME.lock` holding the
/// process id. A second command that would write the same output refuses
/// while the first lives; a lock left by a process that died (SIGKILL) is
/// taken over. Removed when dropped.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
}

impl OutputLock {
    /// Takes the lock of `output` (`what` names it in messages).
    pub fn acquire(what: &str, output: &Path) -> Result<Self> {
        let name = output
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let lock = output.with_file_name(format!(".{name}.lock"));
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&lock)
            {
                Ok(mut f) => {
                    f.write_all(format!("{}\n", std::process::id()).as_bytes())
                        .map_err(|e| Error::io(&lock, e))?;
                    return Ok(Self { path: lock });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let owner = std::fs::read_to_string(&lock)
                        .ok()
                        .and_then(|s| s.trim().parse::<u32>().ok());
                    match owner {
                        Some(pid) if pid != std::process::id() && alive(pid) => {
                            return Err(output_error(
                                output,
                                format!(
                                    "another simppm (pid {pid}) is writing this {what}: wait for it to end or \
                                     choose another path (if no such render runs, remove {})",
                                    lock.display()
                                ),
                            ));
                        }
                        // Stale (its process is gone) or unreadable while
                        // being written: try again.
                        Some(_) => {
                            let _ = std::fs::remove_file(&lock);
                        }
                        None => std::thread::sleep(std::time::Duration::from_millis(20)),
                    }
                }
                Err(e) => return Err(Error::io(&lock, e)),
            }
        }
        Err(output_error(
            output,
            format!("cannot take the lock {} of this {what}", lock.display()),
        ))
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether process `pid` runs (Linux: `/proc/PID`; elsewhere assumed).
fn alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.is_dir() || proc.join(pid.to_string()).exists()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_checked_against_inputs_each_other_and_the_filesystem() {
        let dir = tempfile::tempdir().expect("tempdir");
        let scene = dir.path().join("s.toml");
        std::fs::write(&scene, "x").expect("write");
        let out = dir.path().join("o.exr");
        let inputs = [("scene", scene.as_path())];
        check_outputs(&[("image", &out)], &inputs).expect("fine");
        // The scene by another spelling, and through a symbolic link.
        let other = dir.path().join(".").join("s.toml");
        let e = check_outputs(&[("state", &other)], &inputs).expect_err("input");
        assert!(e.to_string().contains("would overwrite the scene"), "{e}");
        #[cfg(unix)]
        {
            let link = dir.path().join("link.toml");
            std::os::unix::fs::symlink(&scene, &link).expect("symlink");
            assert!(check_outputs(&[("state", &link)], &inputs).is_err());
        }
        let e = check_outputs(&[("image", &out), ("state", &out)], &[]).expect_err("twice");
        assert!(e.to_string().contains("the state and the image"), "{e}");
        let e = check_outputs(&[("image", dir.path())], &[]).expect_err("dir");
        assert!(e.to_string().contains("names a directory"), "{e}");
        let e = check_outputs(&[("image", &dir.path().join("no/such/o.exr"))], &[]).expect_err("dir");
        assert!(e.to_string().contains("does not exist"), "{e}");
        // Nothing left behind by the probes.
        let left: Vec<_> = std::fs::read_dir(dir.path()).expect("list").collect();
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn a_lock_refuses_a_second_writer_and_takes_over_a_dead_ones() {
        let dir = tempfile::tempdir().expect("tempdir");
        let out = dir.path().join("o.exr");
        let held = OutputLock::acquire("image", &out).expect("first");
        // A live owner (this test pretends to be another process: pid 1 runs).
        std::fs::write(dir.path().join(".o.exr.lock"), "1\n").expect("write");
        let e = OutputLock::acquire("image", &out).expect_err("live owner");
        assert!(e.to_string().contains("pid 1"), "{e}");
        // A dead owner's lock is taken over.
        std::fs::write(dir.path().join(".o.exr.lock"), "4294967295\n").expect("write");
        let again = OutputLock::acquire("image", &out).expect("stale lock");
        drop(held);
        drop(again);
        assert!(!dir.path().join(".o.exr.lock").exists());
    }

    #[test]
    fn temporary_names_are_unique() {
        let p = Path::new("/tmp/x.state");
        assert_ne!(temporary_sibling(p), temporary_sibling(p));
    }
}
