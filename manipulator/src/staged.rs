//! All-or-nothing result directories: files are written into a hidden staging directory beside
//! the output directory and moved into it only when every file is complete, so an interrupted or
//! failed run never leaves half a result. Used by `reproduce`, `plan`, `run` and `demo`.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// A fresh, empty staging directory beside `out` (`.NAME.partial-PID`).
pub fn staging_dir(out: &Path) -> std::io::Result<PathBuf> {
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    fs::create_dir_all(parent)?;
    let name = out
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let stage = parent.join(format!(".{name}.partial-{}", std::process::id()));
    if stage.exists() {
        fs::remove_dir_all(&stage)?;
    }
    fs::create_dir_all(&stage)?;
    Ok(stage)
}

/// Moves every file of `stage` into `out` (created if needed), then removes `stage`.
pub fn commit_dir(stage: &Path, out: &Path) -> Result<()> {
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for entry in fs::read_dir(stage)? {
        let entry = entry?;
        let dest = out.join(entry.file_name());
        fs::rename(entry.path(), &dest)
            .with_context(|| format!("moving result to {}", dest.display()))?;
    }
    fs::remove_dir(stage).ok();
    Ok(())
}

/// Runs `fill` on a fresh staging directory beside `out`, then moves everything it wrote into
/// `out`; on any error the staging directory is removed and `out` is left as it was.
pub fn write_staged(out: &Path, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let stage =
        staging_dir(out).with_context(|| format!("staging results for {}", out.display()))?;
    let result = fill(&stage).and_then(|()| commit_dir(&stage, out));
    if result.is_err() {
        fs::remove_dir_all(&stage).ok();
    }
    result
}
