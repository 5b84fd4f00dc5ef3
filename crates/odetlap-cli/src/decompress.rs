//! `odetlap decompress IN.odtl -o OUT`.

use crate::files;
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use odetlap::{DecodeLimits, SampleType};
use odetlap_raster::{Format, Raster};
use std::path::PathBuf;

/// Flags of `decompress`.
#[derive(Args, Debug)]
pub struct DecompressOpt {
    /// Input .odtl file.
    pub input: PathBuf,
    /// Output raster; the format follows the extension (.tif, .hgt, .asc).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Cell type of the output (int16, uint16, int32, float32, float64) [default: the original's].
    #[arg(long = "type", value_name = "TYPE")]
    pub sample_type: Option<String>,
    /// Decode only this window: first row, first column, rows, columns (tiled files
    /// solve only the tiles that reach it; the values equal a full decode's).
    #[arg(long, value_name = "ROW,COL,ROWS,COLS", value_delimiter = ',')]
    pub window: Option<Vec<usize>>,
    /// Largest grid, in cells, to accept: a file claiming more is refused before
    /// anything is allocated for it; the memory limit grows with it [default: 2^26,
    /// 8192x8192, 512 MiB as float64].
    #[arg(long, value_name = "N")]
    pub max_cells: Option<u64>,
    /// Largest memory, in bytes, the decode may take by the decoder's own upper
    /// estimate (9 bytes a cell and 128 a cell of the largest tile) [default: 2 GiB].
    #[arg(long, value_name = "BYTES")]
    pub max_memory: Option<u64>,
    /// Largest untiled grid, in cells, to solve in one piece (its solve takes far more
    /// memory than the grid; tiled files are not limited by it) [default: 2^22].
    #[arg(long, value_name = "N")]
    pub max_solve_cells: Option<u64>,
    /// Write a Cloud-Optimized GeoTIFF (.tif output only): 256x256 tiles, deflate with a
    /// predictor, overviews by averaging, in the layout of GDAL's COG driver.
    #[arg(long)]
    pub cog: bool,
    /// Overwrite the output if it exists.
    #[arg(long)]
    pub force: bool,
    /// Print nothing but errors (no progress bar, no summary).
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(opt: DecompressOpt) -> Result<()> {
    let format = files::output_format(&opt.output)?;
    if opt.cog && format != Format::GeoTiff {
        bail!(
            "{}: --cog writes a GeoTIFF; name the output .tif",
            opt.output.display()
        );
    }
    files::check_output(&opt.output, &opt.input, opt.force)?;
    let override_type = match &opt.sample_type {
        Some(name) => Some(SampleType::from_name(name).with_context(|| {
            format!("--type {name:?}: expected int16, uint16, int32, float32 or float64")
        })?),
        None => None,
    };
    let bytes = files::read_bytes(&opt.input)?;
    let label = opt.input.display().to_string();
    let window = match &opt.window {
        None => None,
        Some(w) => {
            let &[row, col, rows, cols] = w.as_slice() else {
                bail!("--window: expected ROW,COL,ROWS,COLS (four numbers)");
            };
            Some(odetlap::Rect {
                r0: row,
                r1: row.saturating_add(rows),
                c0: col,
                c1: col.saturating_add(cols),
            })
        }
    };
    let bar = ProgressBar::new(0);
    bar.set_draw_target(if opt.quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    });
    bar.set_style(
        ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {pos}/{len} tiles  eta {eta}")
            .expect("valid template"),
    );
    let mut limits = DecodeLimits::default();
    if let Some(n) = opt.max_solve_cells {
        limits.max_solve_cells = n;
    }
    if let Some(n) = opt.max_cells {
        limits = limits.with_max_cells(n);
    }
    if let Some(n) = opt.max_memory {
        limits.max_memory = n;
    }
    let decoded = crate::files::decode(&bytes, &limits, window, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    });
    bar.finish_and_clear();
    let decoded = decoded
        .map_err(limit_hint)
        .with_context(|| format!("decoding {label}"))?;
    let mut meta = decoded.meta;
    if let Some(w) = &opt.window {
        meta.georef = odetlap_raster::shift_georef(&meta, w[0], w[1]);
    }
    if let Some(t) = override_type {
        meta.sample_type = t;
        if let Some(nd) = meta.nodata {
            if !t.holds(nd) {
                bail!(
                    "--type {}: the nodata value {nd} does not fit that type",
                    t.name()
                );
            }
        }
    }
    if format == Format::Hgt && meta.sample_type != SampleType::I16 {
        if override_type.is_some() {
            bail!("{}: .hgt files hold int16 only", opt.output.display());
        }
        meta.sample_type = SampleType::I16;
        meta.nodata = Some(-32768.0);
    }
    if format == Format::Hgt {
        warn_hgt_name(&opt.output, &meta, decoded.grid.rows(), decoded.grid.cols());
    }
    let raster = Raster {
        grid: decoded.grid,
        meta,
    };
    let mut out = Vec::new();
    if opt.cog {
        odetlap_raster::write_cog(&raster, &mut out)
    } else {
        odetlap_raster::write(&raster, format, &mut out)
    }
    .with_context(|| format!("writing {}", opt.output.display()))?;
    files::write_atomic(&opt.output, &out, opt.force)?;
    if opt.quiet {
        return Ok(());
    }
    println!(
        "wrote {} ({}x{} {}, {})",
        opt.output.display(),
        raster.grid.rows(),
        raster.grid.cols(),
        raster.meta.sample_type.name(),
        if opt.cog {
            "Cloud-Optimized GeoTIFF"
        } else {
            format.name()
        }
    );
    Ok(())
}

/// A decoder limit's error with the flag that raises it.
fn limit_hint(e: odetlap::Error) -> anyhow::Error {
    match &e {
        odetlap::Error::LimitExceeded {
            limit: odetlap::Limit::Cells,
            ..
        } => anyhow::anyhow!("{e}; raise the limit with --max-cells N"),
        odetlap::Error::LimitExceeded {
            limit: odetlap::Limit::Memory,
            ..
        } => anyhow::anyhow!("{e}; raise the limit with --max-memory BYTES"),
        _ => e.into(),
    }
}

/// An `.hgt` file is georeferenced by its name alone: say so when the name will not carry
/// the grid's georeferencing.
fn warn_hgt_name(output: &std::path::Path, meta: &odetlap::RasterMeta, rows: usize, cols: usize) {
    let name = output
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    match odetlap_raster::hgt_tile_name(meta, rows, cols) {
        Some(want) if !want.eq_ignore_ascii_case(&name) => eprintln!(
            "odetlap: warning: {}: an .hgt file is georeferenced by its name; this tile should be named {want}",
            output.display()
        ),
        None if !meta.georef.is_empty() => eprintln!(
            "odetlap: warning: {}: the georeferencing is not that of a 1-degree SRTM tile; .hgt cannot keep it",
            output.display()
        ),
        _ => {}
    }
}
