//! `odetlap compress IN -o OUT.odtl`.

use crate::config_opt::ConfigOpt;
use crate::files;
use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
#[cfg(feature = "research")]
use odetlap::research::{Compressed, IterationStats, StopReason};
#[cfg(not(feature = "research"))]
use odetlap::Compressed;
use odetlap::{ErrorStats, Grid};
use std::path::PathBuf;
use std::time::Instant;

/// Flags of `compress`.
#[derive(Args, Debug)]
pub struct CompressOpt {
    /// Input raster (.tif, .hgt, .asc; read only: .bil/.bip/.bsq with their .hdr, .dt0-.dt2, .dem).
    pub input: PathBuf,
    /// Output .odtl file.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Overwrite the output if it exists.
    #[arg(long)]
    pub force: bool,
    /// Print nothing but errors (no progress bar, no summary).
    #[arg(short, long)]
    pub quiet: bool,
    /// Largest file in bytes: the lattice method searches its spacing, value step, detail
    /// layer and error bound for the best balance of RMS and max error that fits (of the
    /// files within 3% of the lowest RMS, the smallest RMS^2 x max; with --max-error: the
    /// smallest RMS within the bound).
    #[arg(long, value_name = "N")]
    pub bytes: Option<usize>,
    #[command(flatten)]
    pub config: ConfigOpt,
}

pub fn run(opt: CompressOpt) -> Result<()> {
    files::check_output(&opt.output, &opt.input, opt.force)?;
    let raster = files::read_raster(&opt.input)?;
    let label = opt.input.display().to_string();
    let (config, default) = opt
        .config
        .to_config_for(opt.bytes, &raster.grid)
        .with_context(|| format!("compressing {label}"))?;
    let start = Instant::now();
    let out = compress_with_progress(&raster.grid, &raster.meta, &config, opt.quiet)
        .with_context(|| format!("compressing {label}"))?;
    let seconds = start.elapsed().as_secs_f64();
    files::write_atomic(&opt.output, &out.bytes, opt.force)?;
    if opt.quiet {
        return Ok(());
    }
    println!(
        "{label}: {}x{} {}, {} valid cells",
        raster.grid.rows(),
        raster.grid.cols(),
        raster.meta.sample_type.name(),
        raster.grid.valid_count()
    );
    if let Some(e) = default {
        println!(
            "target max error {e} (the default: {}% of the elevation range; set --max-error, --bytes or --max-rms)",
            odetlap::Config::DEFAULT_RANGE_FRACTION * 100.0
        );
    }
    print_summary(&raster.grid, &out, seconds);
    println!("wrote {}", opt.output.display());
    Ok(())
}

/// Where a progress bar draws: stderr, or nowhere under `-q`.
fn draw_target(quiet: bool) -> ProgressDrawTarget {
    if quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    }
}

/// Runs the library's compress with an indicatif spinner on a terminal.
#[cfg(not(feature = "research"))]
pub fn compress_with_progress(
    grid: &Grid,
    meta: &odetlap::RasterMeta,
    config: &odetlap::CompressConfig,
    quiet: bool,
) -> odetlap::Result<Compressed> {
    let bar = ProgressBar::new_spinner();
    bar.set_draw_target(draw_target(quiet));
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] compressing")
            .expect("valid template"),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let out = odetlap::compress_with(grid, meta, config);
    bar.finish_and_clear();
    out
}

/// Runs the library's compress (any method) with an indicatif bar on a terminal.
#[cfg(feature = "research")]
pub fn compress_with_progress(
    grid: &Grid,
    meta: &odetlap::RasterMeta,
    config: &odetlap::CompressConfig,
    quiet: bool,
) -> odetlap::Result<Compressed> {
    let budget = config.stop().effective().points();
    // An invalid tiling gets no bar; the library refuses it with its own error.
    let tiles = config
        .tiling(grid.rows(), grid.cols())
        .and_then(|t| odetlap::layout::Layout::new(grid.rows(), grid.cols(), t).ok())
        .map(|l| l.count());
    let bar = match (tiles, budget) {
        (Some(n), _) | (None, Some(n)) => ProgressBar::new(n as u64),
        (None, None) => ProgressBar::new_spinner(),
    };
    let unit = if tiles.is_some() { "tiles" } else { "points" };
    bar.set_draw_target(draw_target(quiet));
    bar.set_style(
        ProgressStyle::with_template(
            &format!("{{spinner}} [{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {unit}  {{msg}}  eta {{eta}}"),
        )
        .expect("valid template"),
    );
    let mut progress = |s: &IterationStats| {
        if tiles.is_some() {
            // Tiled runs report once per finished tile.
            bar.set_position(s.iteration as u64);
            bar.set_message(format!(
                "{} points  last tile RMS {:.3}",
                s.points, s.stats.rms
            ));
        } else {
            bar.set_position(s.points as u64);
            bar.set_message(format!("iteration {}  RMS {:.3}", s.iteration, s.stats.rms));
        }
    };
    let out = odetlap::research::compress(grid, meta, config, &mut progress);
    bar.finish_and_clear();
    out
}

#[cfg(feature = "research")]
fn stop_text(s: StopReason) -> &'static str {
    match s {
        StopReason::MaxRms => "RMS target reached",
        StopReason::RelRms => "relative RMS target reached",
        StopReason::Points => "point budget reached",
        StopReason::Iterations => "iteration count reached",
        StopReason::Exhausted => "no cell left to add",
        StopReason::Settings => "fitted points placed",
        _ => "stopped",
    }
}

/// The lines `compress` and `demo` print after compressing: what the method did, the
/// size, the error and the time.
pub fn print_summary(grid: &Grid, out: &Compressed, seconds: f64) {
    let raw = grid.len() * 2;
    println!("{}", method_line(out));
    println!(
        "bytes  {} (ratio {:.1}:1 against 2 bytes a cell)",
        out.bytes.len(),
        raw as f64 / out.bytes.len() as f64
    );
    print_errors(grid, &out.stats);
    println!("time   {seconds:.2} s");
}

/// What the method did: the lattices of a lattice file, the points and the loop's stop
/// of the paper's method.
fn method_line(out: &Compressed) -> String {
    let info = odetlap::inspect(&out.bytes).ok();
    let lattices = info.as_ref().map(|i| i.lattice.as_slice()).unwrap_or(&[]);
    if let (Some(i), false) = (&info, lattices.is_empty()) {
        let spacing = lattices.iter().map(|l| l.0.max(l.1));
        let (lo, hi) = spacing.fold((usize::MAX, 0), |(a, b), s| (a.min(s), b.max(s)));
        let every = if lo == hi {
            format!("every {lo} cells")
        } else {
            format!("every {lo} to {hi} cells")
        };
        let tiles = i.tiles.map_or(1, |t| t.1);
        return format!(
            "method lattice: {} lattice{} {every} ({} nodes) in {tiles} tile{}",
            lattices.len(),
            if lattices.len() == 1 { "" } else { "s" },
            out.points,
            if tiles == 1 { "" } else { "s" },
        );
    }
    #[cfg(feature = "research")]
    {
        let iterations = out.history.len().saturating_sub(1);
        format!(
            "points {} after {iterations} iterations ({})",
            out.points,
            stop_text(out.stop)
        )
    }
    #[cfg(not(feature = "research"))]
    format!("{} nodes", out.points)
}

/// RMS / mean / max line with the elevation range.
pub fn print_errors(grid: &Grid, s: &ErrorStats) {
    let range = grid.range().map(|(lo, hi)| hi - lo).unwrap_or(0.0);
    println!(
        "error  RMS {:.4}  mean {:.4}  max {:.4}  (elevation range {range}, {} cells)",
        s.rms, s.mean_abs, s.max_abs, s.cells
    );
}
