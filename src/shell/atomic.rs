//! Files that appear complete or not at all: written under `NAME.partial`,
//! fsynced, and renamed into place only when the writer says it is done.

use super::ShellError;
use std::fs::File;
use std::path::{Path, PathBuf};

/// A file being written under a temporary name; dropped without
/// [`AtomicFile::commit`], the temporary file is removed.
#[derive(Debug)]
pub struct AtomicFile {
    file: File,
    temp: PathBuf,
    path: PathBuf,
    committed: bool,
}

impl AtomicFile {
    /// Start writing `path` (as `path.partial` until committed).
    pub fn create(path: &Path) -> Result<Self, ShellError> {
        let mut name = path.file_name().unwrap_or_default().to_os_string();
        name.push(".partial");
        let temp = path.with_file_name(name);
        let file = File::create(&temp)
            .map_err(|e| ShellError::Data(format!("{}: cannot create: {e}", temp.display())))?;
        Ok(Self {
            file,
            temp,
            path: path.to_owned(),
            committed: false,
        })
    }

    /// The file to write into.
    pub fn file(&self) -> &File {
        &self.file
    }

    /// Flush to disk and rename into place.
    pub fn commit(mut self) -> Result<(), ShellError> {
        self.file
            .sync_all()
            .map_err(|e| ShellError::Data(format!("{}: {e}", self.temp.display())))?;
        std::fs::rename(&self.temp, &self.path).map_err(|e| {
            ShellError::Data(format!(
                "{}: cannot rename into place: {e}",
                self.path.display()
            ))
        })?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Write `path` through `f` atomically: it exists, complete, only if `f`
/// succeeded.
pub fn write_atomically<T>(
    path: &Path,
    f: impl FnOnce(&File) -> std::io::Result<T>,
) -> Result<T, ShellError> {
    let out = AtomicFile::create(path)?;
    let value = f(out.file()).map_err(|e| ShellError::Data(format!("{}: {e}", path.display())))?;
    out.commit()?;
    Ok(value)
}
