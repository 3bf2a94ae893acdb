//! What every command does to its files before and after the work: an input must
//! be a regular file, an output may not be one of the inputs, an output is held
//! under an exclusive lock for the whole command, and a whole-file output appears
//! under its name only once complete.
//!
//! Written here rather than taken from a crate: `std::fs::File::try_lock` gives
//! the advisory lock and `rename` the atomic replacement; what is left is the
//! protocol around them (the lock file beside the output, checked to still be the
//! one at its path once locked), about forty lines.

use std::io;
use std::path::{Path, PathBuf};

use crate::IoError;

/// `dir/.tmp-PID.name`: same directory, so the final rename is atomic; the name
/// keeps its extension last, for writers that pick the format by it.
pub(crate) fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".tmp-{}.{name}", std::process::id()))
}

/// Writes `path` through `write`, which is given a temporary path beside it: the
/// temporary file is synced and renamed over `path` only when `write` succeeded,
/// and removed otherwise. A full disk, a failure or a kill leaves `path` as it was.
/// A `path` that exists and is not a regular file (a device, a FIFO) is refused:
/// the rename would replace it (`/dev/null` written as root).
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> io::Result<()>,
) -> io::Result<()> {
    if let Ok(m) = std::fs::symlink_metadata(path)
        && !(m.is_file() || m.is_symlink())
    {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} exists and is not a regular file", path.display()),
        ));
    }
    let tmp = temporary_path(path);
    let result = write(&tmp)
        .and_then(|()| std::fs::File::open(&tmp)?.sync_all())
        .and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Refuses an input that is not a regular file, saying what it is instead (a
/// directory, a FIFO that would block the read, nothing at all).
pub fn regular_input(path: &Path) -> Result<(), IoError> {
    let shown = path.display();
    let meta = std::fs::metadata(path).map_err(|e| {
        IoError::Input(match e.kind() {
            io::ErrorKind::NotFound => format!("{shown}: no such file"),
            _ => format!("cannot read {shown}: {e}"),
        })
    })?;
    if meta.is_dir() {
        return Err(IoError::Input(format!(
            "{shown} is a directory, not a file"
        )));
    }
    if !meta.is_file() {
        return Err(IoError::Input(format!(
            "{shown} is not a regular file (a FIFO, socket or device): give a file"
        )));
    }
    Ok(())
}

/// Whether `a` and `b` name the same existing file (through links, `..`, hard links).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(ma), Ok(mb)) => same_inode(&ma, &mb),
        _ => false,
    }
}

#[cfg(unix)]
fn same_inode(a: &std::fs::Metadata, b: &std::fs::Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_inode(_: &std::fs::Metadata, _: &std::fs::Metadata) -> bool {
    false
}

/// Refuses an `output` that is one of the `inputs` (`(what, path)` pairs), which
/// the command would overwrite with exit 0.
pub fn not_an_input(output: &Path, inputs: &[(&str, &Path)]) -> Result<(), IoError> {
    match inputs.iter().find(|(_, p)| same_file(output, p)) {
        Some((what, p)) => Err(IoError::Input(format!(
            "the output {} is the {what} {}: writing it would destroy the input; give another output",
            output.display(),
            p.display()
        ))),
        None => Ok(()),
    }
}

/// An exclusive hold on an output path for as long as it lives: a second command
/// writing the same output is refused instead of both succeeding with one's data.
/// The lock is `.NAME.lock` beside the output, removed on drop.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    _file: std::fs::File,
}

impl OutputLock {
    /// Takes the lock of `output`, or says which process holds it.
    pub fn acquire(output: &Path) -> Result<OutputLock, IoError> {
        let name = output
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let path = output.with_file_name(format!(".{name}.lock"));
        let fail = |e: io::Error| {
            IoError::Write(format!(
                "cannot lock the output {} (through {}): {e}",
                output.display(),
                path.display()
            ))
        };
        // A holder that removes its lock file between our open and our lock leaves
        // us holding a deleted file: try again on the path's new file.
        for _ in 0..16 {
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(fail)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    return Err(IoError::Input(format!(
                        "the output {} is being written by another dem command{}: wait for it to end or give another output",
                        output.display(),
                        match holder.trim() {
                            "" => String::new(),
                            pid => format!(" (process {pid})"),
                        }
                    )));
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(fail(e)),
            }
            let still_ours = match (std::fs::metadata(&path), file.metadata()) {
                (Ok(a), Ok(b)) => same_inode(&a, &b),
                _ => false,
            };
            if still_ours {
                use std::io::Write;
                let mut f = &file;
                let _ = f.set_len(0);
                let _ = write!(f, "{}", std::process::id());
                return Ok(OutputLock { path, _file: file });
            }
        }
        Err(fail(io::Error::other("the lock file keeps changing")))
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still held, so that no one locks a file about to vanish
        // without noticing (see `acquire`).
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Where a command that writes one file puts it, from its `-o`: the path as given,
/// or `default_name`'s file name inside it when it names a directory (an existing
/// one, or a path ending in `/`), as `cp` reads its destination.
pub fn output_in(given: &Path, default_name: &Path) -> PathBuf {
    let trailing = given.as_os_str().as_encoded_bytes().last() == Some(&b'/');
    match default_name.file_name() {
        Some(name) if trailing || given.is_dir() => given.join(name),
        _ => given.to_path_buf(),
    }
}

/// Refuses an output path that cannot be written safely, before any work: empty, a
/// directory, an existing file that is not a regular one, or in a directory that
/// does not exist.
pub fn writable_output(path: &Path) -> Result<(), IoError> {
    if path.as_os_str().is_empty() {
        return Err(IoError::Input("the output path is empty".into()));
    }
    if path.is_dir() {
        return Err(IoError::Input(format!(
            "output {} is a directory; give a file name",
            path.display()
        )));
    }
    // A device or FIFO would be replaced by the final rename (`-o /dev/null` run
    // as root would delete the device).
    if let Ok(m) = std::fs::metadata(path)
        && !m.is_file()
    {
        return Err(IoError::Input(format!(
            "output {} exists and is not a regular file (a device, FIFO or socket); give a file name",
            path.display()
        )));
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(IoError::Input(format!(
            "output directory {} does not exist (output {})",
            dir.display(),
            path.display()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_of_an_output_is_refused_until_the_first_ends() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run.h5");
        let first = OutputLock::acquire(&out).unwrap();
        let e = OutputLock::acquire(&out).unwrap_err().to_string();
        assert!(e.contains("being written by another dem command"), "{e}");
        assert!(e.contains(&std::process::id().to_string()), "{e}");
        drop(first);
        assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none());
        OutputLock::acquire(&out).unwrap();
    }

    #[test]
    fn a_failed_atomic_write_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("fig.png");
        std::fs::write(&out, b"old").unwrap();
        let e = write_atomically(&out, |tmp| {
            std::fs::write(tmp, b"half")?;
            Err(io::Error::other("disk full"))
        });
        assert!(e.is_err());
        assert_eq!(std::fs::read(&out).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomically(&out, |tmp| std::fs::write(tmp, b"new")).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"new");
        // A directory (as a device or FIFO would be) is never replaced.
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        assert!(write_atomically(&sub, |tmp| std::fs::write(tmp, b"x")).is_err());
        assert!(sub.is_dir());
    }

    #[test]
    fn an_output_that_is_an_input_is_refused_through_any_spelling() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("domain.h5");
        std::fs::write(&input, b"x").unwrap();
        let other = dir.path().join("sub/../domain.h5");
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        let e = not_an_input(&other, &[("domain file", &input)]).unwrap_err();
        assert!(e.to_string().contains("would destroy the input"), "{e}");
        assert!(not_an_input(&dir.path().join("new.h5"), &[("domain file", &input)]).is_ok());
    }
}
