//! Files: atomic writes (a crash never leaves a half-written file) and reads
//! with errors that name the path.

use crate::error::{MelpError, Result};
use std::fs;
use std::io::Write;
use std::path::Path;

fn io_error(path: &Path, error: impl std::fmt::Display) -> MelpError {
    MelpError::Io {
        path: path.display().to_string(),
        message: error.to_string(),
    }
}

/// Writes `contents` to a temporary file beside `path`, syncs it and renames
/// it over `path`: readers see the old file or the new one, never a mix.
pub fn write_atomic(path: &Path, contents: &str) -> Result<()> {
    let file_name = path
        .file_name()
        .ok_or_else(|| io_error(path, "not a file path"))?
        .to_string_lossy();
    let temporary = path.with_file_name(format!(".{file_name}.{}.tmp", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut file = fs::File::create(&temporary)?;
        file.write_all(contents.as_bytes())?;
        file.sync_all()?;
        fs::rename(&temporary, path)
    };
    write().map_err(|e| {
        let _ = fs::remove_file(&temporary);
        io_error(path, e)
    })
}

/// The whole file as text.
pub fn read(path: &Path) -> Result<String> {
    fs::read_to_string(path).map_err(|e| io_error(path, e))
}

/// Parses JSON text read from `path`.
pub fn parse<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| io_error(path, e))
}

/// The error of a file that parsed but holds an invalid state: the path,
/// then what is wrong.
pub fn invalid(path: &Path, error: MelpError) -> MelpError {
    io_error(path, error)
}
