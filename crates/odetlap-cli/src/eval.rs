//! `odetlap eval ORIGINAL RECONSTRUCTED`.

use crate::files;
use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;

/// Flags of `eval`.
#[derive(Args, Debug)]
pub struct EvalOpt {
    /// The original raster.
    pub original: PathBuf,
    /// The reconstruction (any supported raster format).
    pub reconstructed: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(opt: EvalOpt) -> Result<()> {
    let a = files::read_raster(&opt.original)?;
    let b = files::read_raster(&opt.reconstructed)?;
    let (ga, gb) = (&a.grid, &b.grid);
    if (ga.rows(), ga.cols()) != (gb.rows(), gb.cols()) {
        bail!(
            "{} is {}x{} but {} is {}x{}",
            opt.original.display(),
            ga.rows(),
            ga.cols(),
            opt.reconstructed.display(),
            gb.rows(),
            gb.cols()
        );
    }
    let stats = odetlap::compare(ga, gb);
    let lost = (0..ga.len())
        .filter(|&i| ga.is_valid(i) && !gb.is_valid(i))
        .count();
    let extra = (0..ga.len())
        .filter(|&i| !ga.is_valid(i) && gb.is_valid(i))
        .count();
    let (lo, hi) = ga.range().unwrap_or((f64::NAN, f64::NAN));
    if opt.json {
        let v = serde_json::json!({
            "original": opt.original.display().to_string(),
            "reconstructed": opt.reconstructed.display().to_string(),
            "rows": ga.rows(),
            "cols": ga.cols(),
            "valid_cells": stats.cells,
            "rms": stats.rms,
            "mean_abs": stats.mean_abs,
            "max_abs": if stats.max_abs.is_finite() { serde_json::json!(stats.max_abs) } else { serde_json::json!(null) },
            "elevation_min": lo,
            "elevation_max": hi,
            "elevation_range": hi - lo,
            "voids_lost": lost,
            "voids_filled": extra,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "cells      {}x{}, {} valid in the original",
            ga.rows(),
            ga.cols(),
            stats.cells
        );
        println!("RMS        {:.4}", stats.rms);
        println!("mean abs   {:.4}", stats.mean_abs);
        println!("max abs    {:.4}", stats.max_abs);
        println!("elevation  {lo} to {hi} (range {})", hi - lo);
        if stats.cells > 0 {
            println!(
                "RMS/range  {:.3}%",
                100.0 * stats.rms / (hi - lo).max(f64::MIN_POSITIVE)
            );
        }
        if lost > 0 || extra > 0 {
            println!("void cells differ: {lost} valid cells lost, {extra} void cells filled");
        }
    }
    Ok(())
}
