//! Output files (`--out`, `--record`): one place that decides how a path is written.
//!
//! * A new path or an existing regular file is written to a temporary file in the same
//!   directory and renamed over it when complete, so a failed run leaves no half-written file
//!   (an existing file keeps its permissions).
//! * An existing symbolic link is resolved: its target is written as above and the link stays a
//!   link. A link to a missing target is refused.
//! * Anything else that exists and is not a directory (a FIFO, a character or block device such
//!   as `/dev/null` or `/dev/stdout`, a socket) is written straight through, streaming, and is
//!   never renamed over or replaced.
//!
//! [`check_not_an_input`] refuses an output path that is the same file as one of the command's
//! inputs (before anything is computed or written).

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

/// How an output path is written.
#[derive(Debug, PartialEq, Eq)]
enum Target {
    /// Temporary file next to `path`, renamed over it at the end (`path` is the resolved
    /// target when the given path is a symbolic link).
    Replace {
        path: PathBuf,
        permissions: Option<std::fs::Permissions>,
    },
    /// Opened for writing and written in place (FIFOs, devices, sockets).
    Stream(PathBuf),
}

/// Decides how `path` is written (see the module documentation).
fn target_of(path: &Path) -> Result<Target> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Target::Replace {
                path: path.to_path_buf(),
                permissions: None,
            });
        }
        Err(e) => return Err(e).with_context(|| format!("inspecting {}", path.display())),
    };
    let (resolved, meta) = if meta.file_type().is_symlink() {
        let link = std::fs::read_link(path)
            .map(|t| t.display().to_string())
            .unwrap_or_else(|_| "?".into());
        let resolved = std::fs::canonicalize(path).map_err(|e| {
            anyhow!(
                "{} is a symbolic link to {link}, which cannot be resolved ({e}); \
                 give the path of an existing target or a new file",
                path.display()
            )
        })?;
        let meta = std::fs::metadata(&resolved)
            .with_context(|| format!("inspecting {}", resolved.display()))?;
        (resolved, meta)
    } else {
        (path.to_path_buf(), meta)
    };
    if meta.is_dir() {
        bail!("{} is a directory; give the path of a file", path.display());
    }
    if meta.is_file() {
        Ok(Target::Replace {
            path: resolved,
            permissions: Some(meta.permissions()),
        })
    } else {
        Ok(Target::Stream(resolved))
    }
}

/// A file being written; [`OutputFile::finish`] completes it. Dropped unfinished, it leaves
/// no temporary file behind (a streamed special file simply stops receiving data).
pub struct OutputFile {
    writer: Option<BufWriter<File>>,
    /// The temporary file while it is not yet renamed (None when streaming).
    tmp: Option<PathBuf>,
    /// The file finally written (the resolved target of a link).
    path: PathBuf,
}

impl OutputFile {
    /// Opens `path` for writing as described in the module documentation.
    ///
    /// # Errors
    /// A directory, a dangling symbolic link, or an I/O error, naming the path.
    pub fn create(path: &Path) -> Result<Self> {
        match target_of(path)? {
            Target::Stream(p) => {
                let f = OpenOptions::new()
                    .write(true)
                    .open(&p)
                    .with_context(|| format!("opening {} for writing", p.display()))?;
                Ok(Self {
                    writer: Some(BufWriter::new(f)),
                    tmp: None,
                    path: p,
                })
            }
            Target::Replace { path, permissions } => {
                let dir = path
                    .parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .unwrap_or(Path::new("."));
                let name = path
                    .file_name()
                    .with_context(|| format!("{}: not a file name", path.display()))?
                    .to_string_lossy()
                    .into_owned();
                let (f, tmp) = create_temporary(dir, &name)?;
                let out = Self {
                    writer: Some(BufWriter::new(f)),
                    tmp: Some(tmp),
                    path,
                };
                if let (Some(perm), Some(tmp)) = (permissions, &out.tmp) {
                    std::fs::set_permissions(tmp, perm)
                        .with_context(|| format!("setting the permissions of {}", tmp.display()))?;
                }
                Ok(out)
            }
        }
    }

    /// Where the bytes are going now (the temporary file, or the streamed path).
    fn writing(&self) -> &Path {
        self.tmp.as_deref().unwrap_or(&self.path)
    }

    /// Appends `bytes`.
    ///
    /// # Errors
    /// An I/O error naming the file.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        let shown = self.writing().display().to_string();
        self.writer
            .as_mut()
            .context("output already finished")?
            .write_all(bytes)
            .with_context(|| format!("writing {shown}"))
    }

    /// Pushes buffered bytes to the file (for streaming outputs read as they are written).
    ///
    /// # Errors
    /// An I/O error naming the file.
    pub fn flush(&mut self) -> Result<()> {
        let shown = self.writing().display().to_string();
        self.writer
            .as_mut()
            .context("output already finished")?
            .flush()
            .with_context(|| format!("writing {shown}"))
    }

    /// True when the output is a special file written in place (no rename at the end).
    pub fn is_streaming(&self) -> bool {
        self.tmp.is_none()
    }

    /// Completes the file: flushes, and for a regular file syncs and renames the temporary
    /// file over the target.
    ///
    /// # Errors
    /// An I/O error naming the file; the temporary file is removed.
    pub fn finish(mut self) -> Result<()> {
        let shown = self.writing().display().to_string();
        let writer = self.writer.take().context("output already finished")?;
        let f = writer
            .into_inner()
            .map_err(|e| anyhow!("writing {shown}: {}", e.error()))?;
        let Some(tmp) = &self.tmp else {
            return Ok(());
        };
        f.sync_all()
            .with_context(|| format!("syncing {}", tmp.display()))?;
        drop(f);
        std::fs::rename(tmp, &self.path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), self.path.display()))?;
        self.tmp = None;
        Ok(())
    }
}

impl Drop for OutputFile {
    fn drop(&mut self) {
        drop(self.writer.take());
        if let Some(tmp) = self.tmp.take() {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Creates a new temporary file `.{name}.tmp-{pid}[-k]` in `dir` (never opening an existing one).
fn create_temporary(dir: &Path, name: &str) -> Result<(File, PathBuf)> {
    let pid = std::process::id();
    for k in 0..100u32 {
        let tmp = if k == 0 {
            dir.join(format!(".{name}.tmp-{pid}"))
        } else {
            dir.join(format!(".{name}.tmp-{pid}-{k}"))
        };
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((f, tmp)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("creating {}", tmp.display())),
        }
    }
    bail!(
        "creating a temporary file for {name} in {}: 100 names already taken",
        dir.display()
    )
}

/// Writes `contents` to `path` as described in the module documentation: atomically for a
/// new path or a regular file (through a symbolic link to its target), straight through for a
/// FIFO or device.
///
/// # Errors
/// As [`OutputFile::create`] and [`OutputFile::finish`].
pub fn write_atomically(path: &Path, contents: &[u8]) -> Result<()> {
    let mut out = OutputFile::create(path)?;
    out.write_all(contents)?;
    out.finish()
}

/// Refuses `output` (given as `output_flag`) when it is the same regular file as one of
/// `inputs` (`(flag, path)`): same device and inode, through links. A new output path
/// passes, and so does a device or FIFO (written through, never replaced: `--input
/// /dev/stdin --out /dev/stdout` on a terminal is the same device and is fine).
///
/// # Errors
/// A message naming both arguments and both paths.
pub fn check_not_an_input(
    output_flag: &str,
    output: &Path,
    inputs: &[(&str, &Path)],
) -> Result<()> {
    let Ok(out_meta) = std::fs::metadata(output) else {
        return Ok(());
    };
    if !out_meta.is_file() {
        return Ok(());
    }
    for (flag, input) in inputs {
        let Ok(in_meta) = std::fs::metadata(input) else {
            continue;
        };
        if same_file(&out_meta, &in_meta, output, input) {
            bail!(
                "{output_flag} {} is the same file as {flag} {}: writing the output would \
                 replace the input; give another {output_flag} path",
                output.display(),
                input.display()
            );
        }
    }
    Ok(())
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata, _: &Path, _: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata, a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "ultrapose-output-file-{tag}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Temporary files (`.NAME.tmp-PID`) left in `d`.
    pub(crate) fn leftovers(d: &Path) -> usize {
        std::fs::read_dir(d)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .contains(".tmp-")
            })
            .count()
    }

    #[test]
    fn new_and_regular_files_are_replaced_atomically() {
        let d = dir("regular");
        let p = d.join("a.txt");
        write_atomically(&p, b"one").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"one");
        write_atomically(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        // An unfinished file leaves the old contents and no temporary file.
        let mut f = OutputFile::create(&p).unwrap();
        f.write_all(b"half").unwrap();
        drop(f);
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(leftovers(&d), 0);
        let e = write_atomically(&d, b"x").unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn symlinks_are_kept_and_their_target_written() {
        let d = dir("link");
        let target = d.join("target.txt");
        std::fs::write(&target, "old").unwrap();
        let link = d.join("link.txt");
        std::os::unix::fs::symlink("target.txt", &link).unwrap();
        write_atomically(&link, b"new").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        let dangling = d.join("dangling.txt");
        std::os::unix::fs::symlink("missing.txt", &dangling).unwrap();
        let e = write_atomically(&dangling, b"x").unwrap_err().to_string();
        assert!(e.contains("symbolic link to missing.txt"), "{e}");
        assert!(!d.join("missing.txt").exists());
        assert_eq!(leftovers(&d), 0);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn fifos_are_written_through_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let d = dir("fifo");
        let fifo = d.join("out.fifo");
        let status = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(status.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        write_atomically(&fifo, b"streamed").unwrap();
        assert_eq!(reader.join().unwrap(), b"streamed");
        assert!(
            std::fs::symlink_metadata(&fifo)
                .unwrap()
                .file_type()
                .is_fifo()
        );
        assert_eq!(leftovers(&d), 0);
        std::fs::remove_dir_all(&d).unwrap();
    }

    /// A device is written through, never replaced, so it may be an input too (`--input
    /// /dev/stdin --out /dev/stdout` on one terminal).
    #[cfg(unix)]
    #[test]
    fn a_device_may_be_both_input_and_output() {
        let null = Path::new("/dev/null");
        check_not_an_input("--out", null, &[("--input", null)]).unwrap();
    }

    #[test]
    fn an_output_that_is_an_input_is_refused() {
        let d = dir("same");
        let input = d.join("in.csv");
        std::fs::write(&input, "x").unwrap();
        let e = check_not_an_input("--out", &input, &[("--tof", &input)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("--out") && e.contains("--tof"), "{e}");
        // Through another spelling of the path.
        let other = d.join(".").join("in.csv");
        assert!(check_not_an_input("--out", &other, &[("--tof", &input)]).is_err());
        check_not_an_input("--out", &d.join("new.csv"), &[("--tof", &input)]).unwrap();
        std::fs::write(d.join("other.csv"), "y").unwrap();
        check_not_an_input("--out", &d.join("other.csv"), &[("--tof", &input)]).unwrap();
        std::fs::remove_dir_all(&d).unwrap();
    }
}
