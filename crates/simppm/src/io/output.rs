//! Output files: what every command checks before any work (no output is
//! one of its inputs or another of its outputs, and each can be written),
//! unique temporary files beside each output (written, synced, renamed),
//! and a lock per output so that two live renders never write one file.
//!
//! An output is written to a new file that is renamed over its path, so it
//! replaces whatever is there: only a regular file (or nothing) may be.
//! What is at an output's path decides ([`output_target`]), checked up
//! front by [`check_outputs`] (before an hour of rendering) and again by
//! every write (`write_with`, `replace`, the image writers):
//! - nothing, or a regular file: written there;
//! - a symbolic link to a regular file: written *through* it: the new file
//!   goes beside the link's target and is renamed over the target, so the
//!   link stays a link and still names the output;
//! - a directory, FIFO, character or block device (`/dev/null`), socket, a
//!   dangling symbolic link or one to anything but a regular file: refused,
//!   saying what it is (renaming over `/dev/null` would make it a regular
//!   file for the whole system).

use crate::error::{Error, Result};
use crate::io::input::kind_of;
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

/// Where an output at `path` (the `what` of the command, e.g. "state") is
/// written: `path` itself when nothing or a regular file is there, the file
/// a symbolic link resolves to when that is a regular file; anything else
/// is refused (see the [module](self)'s rules).
pub fn output_target(what: &str, path: &Path) -> Result<PathBuf> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(path.to_owned()),
        Err(e) => return Err(Error::io(path, e)),
    };
    let file_type = meta.file_type();
    if file_type.is_file() {
        return Ok(path.to_owned());
    }
    if file_type.is_dir() {
        return Err(output_error(path, format!("the {what} names a directory")));
    }
    if !file_type.is_symlink() {
        return Err(output_error(
            path,
            format!(
                "the {what} is {}, not a regular file: an output replaces what is at its path, \
                 and simppm replaces only regular files: choose another path",
                kind_of(file_type)
            ),
        ));
    }
    let link = std::fs::read_link(path)
        .map(|t| t.display().to_string())
        .unwrap_or_default();
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => path.canonicalize().map_err(|e| Error::io(path, e)),
        Ok(m) => Err(output_error(
            path,
            format!(
                "the {what} is a symbolic link to {link}, which is {}, not a regular file: \
                 simppm writes through a link only to a regular file: choose another path",
                kind_of(m.file_type())
            ),
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(output_error(
            path,
            format!(
                "the {what} is a dangling symbolic link (to {link}, which does not exist): \
                 simppm writes through a link only to an existing regular file: remove the \
                 link or choose another path"
            ),
        )),
        Err(e) => Err(Error::io(path, e)),
    }
}

/// Checks, before any work, the files a command will write (`outputs`,
/// each with what it is, e.g. "state") against the files it reads
/// (`inputs`): no output may be an input or another output, be anything
/// but a regular file or a new name (a symbolic link to a regular file is
/// written through: [`output_target`]), or lie where a file cannot be
/// created.
pub fn check_outputs(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<()> {
    for (i, &(what, path)) in outputs.iter().enumerate() {
        if path.as_os_str().is_empty() || path.file_name().is_none() {
            return Err(output_error(path, format!("the {what} must name a file")));
        }
        let target = output_target(what, path)?;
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
        let dir = match target.parent() {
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
        let probe = temporary_sibling(&target);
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
/// never a part; a crash leaves at most a stray temporary file). `path`
/// must be a new name, a regular file or a link to one ([`output_target`]).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |f| f.write_all(bytes).map_err(|e| Error::io(path, e)))
}

/// [`write_atomically`] with the contents written by `write` (errors
/// reported as it says); every output file goes through here.
pub(crate) fn write_with(path: &Path, write: impl FnOnce(&mut std::fs::File) -> Result<()>) -> Result<()> {
    let target = output_target("output", path)?;
    let tmp = temporary_sibling(&target);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| Error::io(path, e))?;
    let written = write(&mut f).and_then(|()| f.sync_all().map_err(|e| Error::io(path, e)));
    drop(f);
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    replace(&tmp, &target)
}

/// Renames `tmp` over `target` (removing `tmp` if that fails), where
/// `target` is an [`output_target`] (checked again: nothing but a regular
/// file is ever replaced, even one that changed since).
pub(crate) fn replace(tmp: &Path, target: &Path) -> Result<()> {
    let fail = |e: Error| {
        let _ = std::fs::remove_file(tmp);
        Err(e)
    };
    match std::fs::symlink_metadata(target) {
        Ok(m) if m.is_file() => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Ok(m) => {
            return fail(output_error(
                target,
                format!(
                    "the output is {}, not a regular file: not replaced",
                    kind_of(m.file_type())
                ),
            ))
        }
        Err(e) => return fail(Error::io(target, e)),
    }
    std::fs::rename(tmp, target).or_else(|e| fail(Error::io(target, e)))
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
        // Beside the file written (a symbolic link's target), so that two
        // names for one file share one lock.
        let written = output_target(what, output)?;
        let name = written
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let lock = written.with_file_name(format!(".{name}.lock"));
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

    /// The system's `/dev/null` is only ever checked here, never written:
    /// a regression must not be able to replace it.
    #[cfg(unix)]
    #[test]
    fn dev_null_is_refused_as_an_output_without_being_touched() {
        let e = check_outputs(&[("state", Path::new("/dev/null"))], &[]).expect_err("a device");
        assert!(
            e.to_string()
                .contains("/dev/null: the state is a character device, not a regular file"),
            "{e}"
        );
        assert!(output_target("image", Path::new("/dev/null")).is_err());
        use std::os::unix::fs::FileTypeExt;
        let meta = std::fs::symlink_metadata("/dev/null").expect("/dev/null");
        assert!(meta.file_type().is_char_device());
    }

    #[cfg(unix)]
    #[test]
    fn special_files_at_an_output_path_are_refused_and_left_as_they_are() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().expect("tempdir");
        let fifo = dir.path().join("o.state");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("mkfifo");
        assert!(made.success());
        let e = check_outputs(&[("state", &fifo)], &[]).expect_err("a FIFO");
        assert!(e.to_string().contains("the state is a FIFO (named pipe)"), "{e}");
        let e = write_atomically(&fifo, b"state").expect_err("a FIFO");
        assert!(e.to_string().contains("FIFO"), "{e}");
        let e = crate::io::image::write_png(&fifo, 1, 1, &[[0.5; 3]]).expect_err("a FIFO");
        assert!(e.to_string().contains("FIFO"), "{e}");
        let e = crate::io::image::write_exr(&fifo, 1, 1, &[[0.5; 3]]).expect_err("a FIFO");
        assert!(e.to_string().contains("FIFO"), "{e}");
        let e = OutputLock::acquire("state", &fifo).expect_err("a FIFO");
        assert!(e.to_string().contains("FIFO"), "{e}");
        let still = std::fs::symlink_metadata(&fifo).expect("still there");
        assert!(still.file_type().is_fifo(), "the FIFO was replaced");
        // A character device of our own (root may make one): the same
        // device as /dev/null, in the temporary directory.
        let dev = dir.path().join("null.exr");
        let made = std::process::Command::new("mknod")
            .arg(&dev)
            .args(["c", "1", "3"])
            .status();
        if made.is_ok_and(|s| s.success()) {
            let e = write_atomically(&dev, b"x").expect_err("a device");
            assert!(e.to_string().contains("a character device"), "{e}");
            let meta = std::fs::symlink_metadata(&dev).expect("still there");
            assert!(meta.file_type().is_char_device(), "the device was replaced");
        }
        // A socket.
        let sock = dir.path().join("s.png");
        let _listener = std::os::unix::net::UnixListener::bind(&sock).expect("bind");
        let e = check_outputs(&[("preview", &sock)], &[]).expect_err("a socket");
        assert!(e.to_string().contains("the preview is a socket"), "{e}");
        // Nothing left behind.
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .expect("list")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    }

    #[cfg(unix)]
    #[test]
    fn a_symbolic_link_to_a_regular_file_is_written_through_and_stays_a_link() {
        let dir = tempfile::tempdir().expect("tempdir");
        let real_dir = dir.path().join("real");
        std::fs::create_dir(&real_dir).expect("mkdir");
        let target = real_dir.join("r.state");
        std::fs::write(&target, b"old").expect("write");
        let link = dir.path().join("link.state");
        std::os::unix::fs::symlink(&target, &link).expect("symlink");
        check_outputs(&[("state", &link)], &[]).expect("a link to a file");
        write_atomically(&link, b"new").expect("written through");
        assert!(std::fs::symlink_metadata(&link)
            .expect("link")
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(&target).expect("target"), b"new");
        // The images too; the lock lies beside the file written.
        let png = real_dir.join("r.png");
        std::fs::write(&png, b"old").expect("write");
        let png_link = dir.path().join("l.png");
        std::os::unix::fs::symlink(&png, &png_link).expect("symlink");
        {
            let _lock = OutputLock::acquire("preview", &png_link).expect("lock");
            assert!(real_dir.join(".r.png.lock").exists());
            assert!(!dir.path().join(".l.png.lock").exists());
        }
        crate::io::image::write_png(&png_link, 1, 1, &[[0.5; 3]]).expect("written through");
        assert!(std::fs::symlink_metadata(&png_link)
            .expect("link")
            .file_type()
            .is_symlink());
        assert!(std::fs::read(&png).expect("png").starts_with(b"\x89PNG"));
        // A dangling link and a link to a FIFO are refused, left as they are.
        let dangling = dir.path().join("d.exr");
        std::os::unix::fs::symlink(dir.path().join("nothing.exr"), &dangling).expect("symlink");
        let e = check_outputs(&[("image", &dangling)], &[]).expect_err("dangling");
        assert!(e.to_string().contains("dangling symbolic link"), "{e}");
        let e = crate::io::image::write_exr(&dangling, 1, 1, &[[0.5; 3]]).expect_err("dangling");
        assert!(e.to_string().contains("dangling"), "{e}");
        assert!(!dir.path().join("nothing.exr").exists());
        let fifo = dir.path().join("p");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("mkfifo");
        assert!(made.success());
        let to_fifo = dir.path().join("p.state");
        std::os::unix::fs::symlink(&fifo, &to_fifo).expect("symlink");
        let e = check_outputs(&[("state", &to_fifo)], &[]).expect_err("to a FIFO");
        assert!(e.to_string().contains("symbolic link to"), "{e}");
        assert!(e.to_string().contains("a FIFO"), "{e}");
        let e = write_atomically(&to_fifo, b"x").expect_err("to a FIFO");
        assert!(e.to_string().contains("a FIFO"), "{e}");
        assert!(std::fs::symlink_metadata(&to_fifo)
            .expect("link")
            .file_type()
            .is_symlink());
        // A link to a directory.
        let to_dir = dir.path().join("dir.exr");
        std::os::unix::fs::symlink(&real_dir, &to_dir).expect("symlink");
        let e = check_outputs(&[("image", &to_dir)], &[]).expect_err("to a directory");
        assert!(e.to_string().contains("a directory"), "{e}");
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
