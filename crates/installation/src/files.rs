//! Reading the installation's small setup files (`MICS.toml`, `REF.toml`, `NOISE.toml`)
//! with their size limit: a leaf both the description and the noise model use.

use std::io::Read;
use std::path::Path;

use ultrapose_ingest::setup::MAX_SETUP_FILE_BYTES;

use crate::error::{InstallationError, Result};

/// The first `MAX_SETUP_FILE_BYTES + 1` bytes of a setup file: enough for the parser to
/// refuse a larger one with its own message, without reading a huge file into memory.
///
/// # Errors
/// [`InstallationError::Read`] naming the file.
pub fn read_setup_file(path: &Path) -> Result<Vec<u8>> {
    let limit = MAX_SETUP_FILE_BYTES as u64 + 1;
    let mut data = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit).read_to_end(&mut data))
        .map_err(|source| InstallationError::Read {
            path: path.display().to_string(),
            source,
        })?;
    Ok(data)
}
