//! `--mcap FILE` and `--serve ADDRESS`: where a command's log for 3-D viewers goes.
//!
//! The log is written through [`OutputFile`] like every output: to a temporary sibling
//! renamed over `FILE` when complete, so a failed or interrupted run leaves no half-written
//! file. The MCAP writer builds each chunk in memory and writes it whole (no seeking), so a
//! FIFO works too. The messages and channels are `ultrapose_mcap`'s.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use ultrapose_mcap::{Channel, LiveServer, McapSink, Sink};

use crate::output_file::OutputFile;

/// [`OutputFile`] as an [`std::io::Write`].
pub struct OutputWriter(OutputFile);

impl std::io::Write for OutputWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0
            .write_all(buf)
            .map_err(|e| std::io::Error::other(format!("{e:#}")))?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.0
            .flush()
            .map_err(|e| std::io::Error::other(format!("{e:#}")))
    }
}

type FileSink = McapSink<ultrapose_mcap::NoSeek<OutputWriter>>;

/// An MCAP file being written.
pub struct McapFile {
    sink: FileSink,
    path: PathBuf,
}

impl McapFile {
    /// Opens `path` (see the module documentation).
    ///
    /// # Errors
    /// As [`OutputFile::create`], or writing the MCAP header.
    pub fn create(path: &Path) -> Result<Self> {
        let out = OutputFile::create(path)?;
        let sink = McapSink::streaming(OutputWriter(out))
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(Self {
            sink,
            path: path.to_path_buf(),
        })
    }

    /// Completes the file (summary, footer, rename).
    ///
    /// # Errors
    /// Writing fails; the temporary file is removed.
    pub fn finish(self) -> Result<()> {
        let w = self
            .sink
            .finish()
            .with_context(|| format!("writing {}", self.path.display()))?;
        w.into_inner().0.finish()
    }
}

/// Writes the log `write` makes into an MCAP file at `path` (see the module documentation)
/// and says it was written.
///
/// # Errors
/// Opening, writing or completing the file (no file is left then).
pub fn write_log(
    path: &Path,
    write: impl FnOnce(McapFile) -> ultrapose_mcap::Result<McapFile>,
) -> Result<()> {
    let file = McapFile::create(path)?;
    let file = write(file).with_context(|| format!("writing {}", path.display()))?;
    file.finish()?;
    crate::output_file::report_written(path);
    Ok(())
}

/// The destinations of one run's log: a file, the live view, or both.
#[derive(Default)]
pub struct Outputs {
    /// `--mcap FILE`.
    pub file: Option<McapFile>,
    /// `--serve ADDRESS`.
    pub live: Option<LiveServer>,
}

impl Outputs {
    /// Opens `--mcap` and `--serve` (announcing the live view's address on standard error).
    ///
    /// # Errors
    /// Opening the file, or binding the address.
    pub fn open(mcap: Option<&Path>, serve: Option<&str>, name: &str) -> Result<Self> {
        let file = mcap.map(McapFile::create).transpose()?;
        let live = match serve {
            Some(a) => {
                let s = LiveServer::bind(a, name)?;
                errln!(
                    "live view on ws://{} (Foxglove: Open connection, Foxglove WebSocket)",
                    s.local_addr()
                );
                Some(s)
            }
            None => None,
        };
        Ok(Self { file, live })
    }

    /// Whether there is any destination.
    pub fn any(&self) -> bool {
        self.file.is_some() || self.live.is_some()
    }

    /// Completes the file, stops the live view (saying what it sent), and says what was
    /// written.
    ///
    /// # Errors
    /// Completing the file.
    pub fn finish(self) -> Result<()> {
        if let Some(live) = self.live {
            let s = live.shutdown();
            errln!(
                "live view: {} viewer connection(s), {} messages sent, {} dropped for slow viewers",
                s.connected,
                s.sent,
                s.dropped
            );
        }
        if let Some(f) = self.file {
            let path = f.path.clone();
            f.finish()?;
            crate::output_file::report_written(&path);
        }
        Ok(())
    }
}

impl Sink for Outputs {
    fn write(&mut self, channel: Channel, time_ns: u64, data: &[u8]) -> ultrapose_mcap::Result<()> {
        if let Some(f) = &mut self.file {
            f.sink.write(channel, time_ns, data)?;
        }
        if let Some(l) = &mut self.live {
            l.write(channel, time_ns, data)?;
        }
        Ok(())
    }

    /// With a file only, the message is encoded straight into the file's chunk.
    fn write_encoded(
        &mut self,
        channel: Channel,
        time_ns: u64,
        buf: &mut Vec<u8>,
        encode: &mut dyn FnMut(&mut Vec<u8>),
    ) -> ultrapose_mcap::Result<()> {
        match (&mut self.file, &mut self.live) {
            (Some(f), None) => f.sink.write_encoded(channel, time_ns, buf, encode),
            _ => {
                buf.clear();
                encode(buf);
                self.write(channel, time_ns, buf)
            }
        }
    }
}

impl Sink for McapFile {
    fn write(&mut self, channel: Channel, time_ns: u64, data: &[u8]) -> ultrapose_mcap::Result<()> {
        self.sink.write(channel, time_ns, data)
    }

    fn write_encoded(
        &mut self,
        channel: Channel,
        time_ns: u64,
        buf: &mut Vec<u8>,
        encode: &mut dyn FnMut(&mut Vec<u8>),
    ) -> ultrapose_mcap::Result<()> {
        self.sink.write_encoded(channel, time_ns, buf, encode)
    }
}
