//! File access for the subcommands: reading rasters and `.odtl` files with the path in
//! every error, and atomic writes that never clobber without `--force`.

use anyhow::{bail, Context, Result};
use odetlap_raster::{Format, Raster};
use std::io::Write;
use std::path::Path;

/// Reads the whole file.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("reading {}", path.display()))
}

/// Reads a raster in any supported format, with the sidecar files beside it that its
/// format reads (a raw band's `.hdr` and `.prj`: `dem.hdr`, `dem.HDR`, or ENVI's
/// `dem.bil.hdr`).
pub fn read_raster(path: &Path) -> Result<Raster> {
    let bytes = read_bytes(path)?;
    let name = path.to_string_lossy();
    let mut sidecar = |ext: &str| {
        let mut appended = path.as_os_str().to_owned();
        appended.push(format!(".{ext}"));
        [
            path.with_extension(ext.to_ascii_lowercase()),
            path.with_extension(ext.to_ascii_uppercase()),
            appended.into(),
        ]
        .iter()
        .find_map(|p| std::fs::read(p).ok())
    };
    odetlap_raster::read_with(&bytes, &name, &mut sidecar)
        .with_context(|| format!("reading {}", path.display()))
}

/// The raster format for an output path, from its extension.
pub fn output_format(path: &Path) -> Result<Format> {
    let format = Format::from_file_name(&path.to_string_lossy()).with_context(|| {
        format!(
            "{}: cannot tell the output format from the extension (use .tif, .hgt or .asc)",
            path.display()
        )
    })?;
    if !format.can_write() {
        bail!(
            "{}: {} files are read, not written (use .tif, .hgt or .asc)",
            path.display(),
            format.name()
        );
    }
    Ok(format)
}

/// Fails early when `output` exists (without `force`) or is the input itself.
pub fn check_output(output: &Path, input: &Path, force: bool) -> Result<()> {
    if let (Ok(a), Ok(b)) = (output.canonicalize(), input.canonicalize()) {
        if a == b {
            bail!("{}: the output would overwrite the input", output.display());
        }
    }
    refuse_existing(output, force)
}

/// Fails early when `output` exists and `force` is not given.
pub fn refuse_existing(output: &Path, force: bool) -> Result<()> {
    if !force && output.exists() {
        bail!(
            "{}: already exists (use --force to overwrite)",
            output.display()
        );
    }
    Ok(())
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so
/// an interrupted run leaves either no file or the whole file.
///
/// A run killed while writing leaves its temporary (`.NAME.XXXXXX.tmp`) behind; the next
/// run writing the same output removes it first. (Two runs writing one output at the same
/// time are not supported: the later removes the other's temporary, and the other fails.)
pub fn write_atomic(path: &Path, bytes: &[u8], force: bool) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let prefix = format!(".{name}.");
    remove_stale_temporaries(dir, &prefix);
    let mut builder = tempfile::Builder::new();
    builder
        .prefix(&prefix)
        .suffix(".tmp")
        .rand_bytes(RAND_CHARS);
    // A temporary file is private (0600) by default; the output is an ordinary file, so ask
    // for 0666 and let the umask decide, as any other program's output.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder
        .tempfile_in(dir)
        .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.as_file().sync_all())
        .with_context(|| format!("writing {}", path.display()))?;
    if force {
        tmp.persist(path)
            .map_err(|e| e.error)
            .with_context(|| format!("writing {}", path.display()))?;
    } else {
        tmp.persist_noclobber(path)
            .map_err(|e| e.error)
            .with_context(|| {
                format!(
                    "writing {} (does it already exist? use --force)",
                    path.display()
                )
            })?;
    }
    Ok(())
}

/// Random characters in a temporary's name (`.NAME.XXXXXX.tmp`).
const RAND_CHARS: usize = 6;

/// Removes the temporaries an interrupted [`write_atomic`] of the same output left in
/// `dir`. Best effort: a file that cannot be removed stays.
fn remove_stale_temporaries(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let n = e.file_name();
        let n = n.to_string_lossy();
        let stale = n.len() == prefix.len() + RAND_CHARS + 4
            && n.starts_with(prefix)
            && n.ends_with(".tmp");
        if stale && e.file_type().is_ok_and(|t| t.is_file()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

#[cfg(feature = "research")]
/// A file name without its folders and extension, for legends and tables.
pub fn stem(name: &str) -> String {
    let base = name.rsplit(['/', '\\']).next().unwrap_or(name);
    base.rsplit_once('.').map_or(base, |(s, _)| s).to_string()
}

#[cfg(all(test, feature = "research"))]
mod tests {
    use super::stem;

    #[test]
    fn stems_drop_folders_and_extension() {
        assert_eq!(stem("/a/b/hill1.tif"), "hill1");
        assert_eq!(stem("N44W072.hgt"), "N44W072");
        assert_eq!(stem("plain"), "plain");
    }
}

/// Decodes `bytes` (the cells of `window`, or all), whichever container this build reads:
/// `.odtl` format 1, and research containers with the `research` feature.
pub fn decode(
    bytes: &[u8],
    limits: &odetlap::DecodeLimits,
    window: Option<odetlap::Rect>,
    progress: &mut dyn FnMut(usize, usize),
) -> odetlap::Result<odetlap::Decompressed> {
    #[cfg(feature = "research")]
    return odetlap::research::decompress_with_progress(bytes, limits, window, progress);
    #[cfg(not(feature = "research"))]
    odetlap::decompress_with_progress(bytes, limits, window, progress)
}
