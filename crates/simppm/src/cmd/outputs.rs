//! Checks of the output paths the commands are given.

use anyhow::{bail, Result};
use simppm::Scene;
use std::path::Path;

/// `--out` names a file in an existing directory.
pub(crate) fn check_output(out: &Path) -> Result<()> {
    if out.as_os_str().is_empty() || out.file_name().is_none() {
        bail!("--out must name a file");
    }
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if name == ".exr" {
        bail!(
            "--out {}: the name is only an extension; name the image, e.g. render.exr",
            out.display()
        );
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: the output directory does not exist", dir.display());
        }
    }
    Ok(())
}

/// `--out` names an EXR (a PNG preview is written beside it).
pub(crate) fn check_exr_output(out: &Path) -> Result<()> {
    check_output(out)?;
    if !out.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr")) {
        bail!(
            "{}: --out must end in .exr (a PNG preview is written beside it)",
            out.display()
        );
    }
    Ok(())
}

/// The files `scene` was loaded from, as inputs no output may overwrite.
pub(crate) fn scene_inputs(scene: &Scene) -> Vec<(&'static str, &Path)> {
    scene.files.iter().map(|f| ("scene file", f.as_path())).collect()
}
