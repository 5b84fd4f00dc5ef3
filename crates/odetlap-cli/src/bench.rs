//! `odetlap bench [DEM...]`: seconds and peak memory of compression and decompression,
//! printed as a table (on `--threads` threads, all cores by default). Without files, a
//! built-in 400x400 synthetic terrain; `--synthetic ROWSxCOLS` makes a larger one.
//! Build with `--release`: debug timings mean nothing.

use crate::config_opt::ConfigOpt;
use crate::files;
use anyhow::{Context, Result};
use clap::Args;
use odetlap::{DecodeLimits, RasterMeta, SampleType};
use std::path::PathBuf;
use std::time::Instant;

/// Flags of `bench`.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct BenchOpt {
    /// `rd`: the rate-distortion sweep under byte budgets.
    #[command(subcommand)]
    pub mode: Option<BenchMode>,
    /// Rasters to measure [default: a built-in 400x400 synthetic terrain].
    pub inputs: Vec<PathBuf>,
    /// Measure a synthetic terrain of this size (made in memory, for example
    /// 10000x10000) instead of the built-in 400x400 one.
    #[arg(long, value_name = "ROWSxCOLS")]
    pub synthetic: Option<String>,
    /// Decompressions to time per file (the fastest is reported).
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Also write the table as CSV to this file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Time the initial selections alone instead (every strategy, --initial points each;
    /// fastest of --repeat runs).
    #[arg(long)]
    pub select: bool,
    /// Largest file in bytes, as `compress --bytes`.
    #[arg(long, value_name = "N")]
    pub bytes: Option<usize>,
    #[command(flatten)]
    pub config: ConfigOpt,
}

fn mib(m: Option<f64>) -> String {
    m.map_or("-".into(), |m| format!("{m:.0}"))
}

/// Peak resident memory of this process so far, in MiB (Linux; `None` elsewhere).
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Benchmarks other than the default table.
#[derive(clap::Subcommand, Debug)]
pub enum BenchMode {
    /// Rate-distortion sweep under byte budgets (the method `compress --bytes` takes: the
    /// lattice method unless the flags ask for another), beside peer codecs.
    Rd(crate::rd::RdOpt),
}

pub fn run(opt: BenchOpt) -> Result<()> {
    if let Some(BenchMode::Rd(rd)) = opt.mode {
        return crate::rd::run(rd);
    }
    let config = opt.config.to_config_with(opt.bytes)?;
    let mut cases = Vec::new();
    if opt.inputs.is_empty() || opt.synthetic.is_some() {
        let (rows, cols) = match &opt.synthetic {
            Some(s) => crate::grid::parse_size(s).context("--synthetic")?,
            None => (400, 400),
        };
        let grid = odetlap::synthetic::fractal_terrain(rows, cols, 800.0, 7);
        cases.push((
            format!("synthetic {rows}x{cols}"),
            grid,
            RasterMeta::new(SampleType::I16),
        ));
    }
    for p in &opt.inputs {
        let r = files::read_raster(p)?;
        let name = p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        cases.push((name, r.grid, r.meta));
    }
    if opt.select {
        return select(&opt, &config, cases);
    }
    println!(
        "{:<40} {:>9} {:>6} {:>7} {:>7} {:>8} {:>8} {:>8} {:>10} {:>10} {:>10} {:>9}",
        "input",
        "cells",
        "points",
        "bytes",
        "ratio",
        "RMS",
        "mean",
        "max",
        "compress s",
        "decomp. s",
        "comp. MiB",
        "peak MiB"
    );
    let mut csv = String::from(
        "input,cells,points,bytes,ratio,rms,mean_abs,max_abs,compress_s,decompress_s,compress_peak_mib,peak_mib\n",
    );
    for (name, grid, meta) in cases {
        let t = Instant::now();
        let out = odetlap::research::compress(&grid, &meta, &config, &mut |_| {})
            .with_context(|| format!("compressing {name}"))?;
        let compress_s = t.elapsed().as_secs_f64();
        let compress_peak = peak_rss_mib();
        let mut decompress_s = f64::INFINITY;
        for _ in 0..opt.repeat.max(1) {
            let t = Instant::now();
            let d = odetlap::research::decompress(&out.bytes, &DecodeLimits::NONE)?;
            decompress_s = decompress_s.min(t.elapsed().as_secs_f64());
            std::hint::black_box(d);
        }
        let ratio = (grid.len() * 2) as f64 / out.bytes.len() as f64;
        let s = &out.stats;
        println!(
            "{:<40} {:>9} {:>6} {:>7} {:>7.1} {:>8.3} {:>8.3} {:>8.3} {:>10.2} {:>10.3} {:>10} {:>9}",
            name,
            grid.len(),
            out.points,
            out.bytes.len(),
            ratio,
            s.rms,
            s.mean_abs,
            s.max_abs,
            compress_s,
            decompress_s,
            mib(compress_peak),
            mib(peak_rss_mib())
        );
        csv.push_str(&format!(
            "{name},{},{},{},{ratio:.2},{:.4},{:.4},{:.4},{compress_s:.3},{decompress_s:.4},{},{}\n",
            grid.len(),
            out.points,
            out.bytes.len(),
            s.rms,
            s.mean_abs,
            s.max_abs,
            mib(compress_peak),
            mib(peak_rss_mib())
        ));
    }
    if let Some(path) = &opt.csv {
        files::write_atomic(path, csv.as_bytes(), true)?;
    }
    println!(
        "({} thread(s); decompression: fastest of {}; comp. MiB: peak resident memory after \
         compression, peak MiB: after decompression, both of the whole process so far, the \
         input grid included)",
        rayon::current_num_threads(),
        opt.repeat.max(1)
    );
    Ok(())
}

/// `bench --select`: seconds of each initial selection.
fn select(
    opt: &BenchOpt,
    config: &odetlap::CompressConfig,
    cases: Vec<(String, odetlap::Grid, RasterMeta)>,
) -> Result<()> {
    use odetlap::research::InitialSelection as I;
    let strategies = [
        ("random", I::Random),
        ("tin", I::Tin),
        ("tin-bfs", I::TinBreadthFirst),
        ("vix", I::Visibility),
        ("lsc", I::LevelSets { slice: None }),
        ("grid", I::Lattice),
    ];
    println!(
        "{:<40} {:<8} {:>7} {:>10}",
        "input", "strategy", "points", "seconds"
    );
    let mut csv = String::from("input,strategy,points,seconds\n");
    for (name, grid, _) in &cases {
        for (label, how) in strategies {
            let mut best = f64::INFINITY;
            let mut n = 0;
            for _ in 0..opt.repeat.max(1) {
                let t = Instant::now();
                let cells = odetlap::research::initial_points(
                    grid,
                    how,
                    config.initial_points(),
                    config.seed(),
                );
                best = best.min(t.elapsed().as_secs_f64());
                n = cells.len();
                std::hint::black_box(cells);
            }
            println!("{name:<40} {label:<8} {n:>7} {best:>10.4}");
            csv.push_str(&format!("{name},{label},{n},{best:.5}\n"));
        }
    }
    if let Some(path) = &opt.csv {
        files::write_atomic(path, csv.as_bytes(), true)?;
    }
    println!("(one thread; fastest of {} runs)", opt.repeat.max(1));
    Ok(())
}
