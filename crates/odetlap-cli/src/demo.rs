//! `odetlap demo`: the main job on a built-in terrain, no file needed.

use crate::compress::{compress_with_progress, print_errors, print_summary};
use crate::config_opt::ConfigOpt;
use anyhow::Result;
use clap::Args;
use odetlap::{DecodeLimits, RasterMeta, SampleType};
use std::time::Instant;

/// Flags of `demo`.
#[derive(Args, Debug)]
pub struct DemoOpt {
    /// Rows and columns of the synthetic terrain.
    #[arg(long, default_value_t = 256)]
    pub size: usize,
    /// Seed of the synthetic terrain.
    #[arg(long, default_value_t = 7)]
    pub terrain_seed: u64,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
    #[command(flatten)]
    pub config: ConfigOpt,
}

pub fn run(opt: DemoOpt) -> Result<()> {
    let grid = odetlap::synthetic::fractal_terrain(opt.size, opt.size, 800.0, opt.terrain_seed);
    let meta = RasterMeta::new(SampleType::I16);
    println!(
        "demo terrain: {0}x{0} int16 fractal terrain (seed {1})",
        opt.size, opt.terrain_seed
    );
    let (config, default) = opt.config.to_config_for(None, &grid)?;
    if let Some(e) = default {
        println!(
            "target: every cell within {e} (the default, {}% of the elevation range; \
             set --max-error, --bytes or --max-rms)",
            odetlap::Config::DEFAULT_RANGE_FRACTION * 100.0
        );
    }
    let start = Instant::now();
    let out = compress_with_progress(&grid, &meta, &config, opt.quiet)?;
    let seconds = start.elapsed().as_secs_f64();
    println!("\ncompress");
    print_summary(&grid, &out, seconds);
    let start = Instant::now();
    let back = crate::files::decode(&out.bytes, &DecodeLimits::NONE, None, &mut |_, _| {})?;
    let seconds = start.elapsed().as_secs_f64();
    let stats = odetlap::compare(&grid, &odetlap::represent(&back.grid, SampleType::I16));
    println!("\ndecompress");
    print_errors(&grid, &stats);
    println!("time   {seconds:.2} s");
    #[cfg(feature = "research")]
    print_history(&out);
    Ok(())
}

/// The research loop's progress, a tenth of its iterations (none for the lattice method).
#[cfg(feature = "research")]
fn print_history(out: &odetlap::research::Compressed) {
    if out.history.is_empty() {
        return;
    }
    println!(
        "\n{:>6} {:>7} {:>10} {:>10} {:>10}",
        "iter", "points", "RMS", "mean", "max"
    );
    let h = &out.history;
    let step = (h.len() / 10).max(1);
    for (i, s) in h.iter().enumerate() {
        if i % step == 0 || i + 1 == h.len() {
            println!(
                "{:>6} {:>7} {:>10.3} {:>10.3} {:>10.3}",
                s.iteration, s.points, s.stats.rms, s.stats.mean_abs, s.stats.max_abs
            );
        }
    }
}
