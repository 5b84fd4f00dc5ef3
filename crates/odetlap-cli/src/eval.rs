//! `odetlap eval ORIGINAL RECONSTRUCTED`.

use crate::{files, render};
use anyhow::{bail, Context, Result};
use clap::Args;
use odetlap::terrain::Spacing;
use odetlap::Grid;
use std::path::{Path, PathBuf};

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
    /// Write pictures into this folder (made if missing): hillshades of both rasters, the
    /// signed error map and, with --odtl, the stored points over the hillshade.
    #[arg(long, value_name = "DIR")]
    pub png: Option<PathBuf>,
    /// The .odtl file the reconstruction came from, to draw its stored points.
    #[arg(long, value_name = "FILE", requires = "png")]
    pub odtl: Option<PathBuf>,
    /// Ground distance between cell centres in metres, for the slope error, instead of
    /// the one from the georeferencing.
    #[arg(long, value_name = "METRES", allow_negative_numbers = true)]
    pub cell_size: Option<f64>,
    /// Overwrite existing pictures.
    #[arg(short, long)]
    pub force: bool,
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
    let spacing = match opt.cell_size {
        Some(m) if m.is_finite() && m > 0.0 => Some((
            Spacing::uniform(ga.rows(), m, m),
            "from --cell-size".to_string(),
        )),
        Some(m) => bail!("--cell-size {m}: must be a positive number of metres"),
        None => odetlap_raster::ground_spacing(&a.meta, ga.rows())
            .or_else(|| odetlap_raster::ground_spacing(&b.meta, gb.rows()))
            .map(|(sp, src)| (sp, src.describe())),
    };
    let slope = spacing
        .as_ref()
        .map(|(sp, _)| odetlap::terrain::compare_slope(ga, gb, sp));
    let spikes = odetlap::terrain::spikes(ga, gb);
    if let Some(dir) = &opt.png {
        let sp = spacing.as_ref().map_or_else(
            || Spacing::uniform(ga.rows(), 1.0, 1.0),
            |(sp, _)| sp.clone(),
        );
        let written = pictures(&opt, dir, ga, gb, &sp)?;
        for p in written {
            eprintln!("wrote {}", p.display());
        }
    }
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
            "slope_rms_deg": slope.map(|s| s.rms),
            "slope_mean_abs_deg": slope.map(|s| s.mean_abs),
            "slope_max_abs_deg": slope.and_then(|s| s.max_abs.is_finite().then_some(s.max_abs)),
            "cell_size_m": spacing.as_ref().map(|(sp, _)| serde_json::json!({
                "dx_mean": sp.dx.iter().sum::<f64>() / sp.dx.len().max(1) as f64,
                "dy": sp.dy,
            })),
            "cell_size_source": spacing.as_ref().map(|(_, src)| src.clone()),
            "spike_cells": spikes.cells,
            "spike_threshold": spikes.threshold,
            "laplacian_max": spikes.largest,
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
        match (&slope, &spacing) {
            (Some(e), Some((sp, src))) => {
                let dx = sp.dx.iter().sum::<f64>() / sp.dx.len().max(1) as f64;
                println!(
                    "slope      RMS {:.3} deg, mean abs {:.3} deg, max {:.3} deg",
                    e.rms, e.mean_abs, e.max_abs
                );
                println!("cell size  {dx:.2} x {:.2} m ({src})", sp.dy);
            }
            _ => println!("slope      not measured: no georeferencing (give --cell-size METRES)"),
        }
        println!(
            "spikes     {} cells curved past the original's largest |Laplacian| {:.3} (the reconstruction's largest {:.3})",
            spikes.cells, spikes.threshold, spikes.largest
        );
        if lost > 0 || extra > 0 {
            println!("void cells differ: {lost} valid cells lost, {extra} void cells filled");
        }
    }
    Ok(())
}

/// Vertical exaggeration of the hillshades.
const EXAGGERATION: f64 = 3.0;

/// Writes the pictures of `--png` and returns their paths.
fn pictures(opt: &EvalOpt, dir: &Path, a: &Grid, b: &Grid, sp: &Spacing) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    // Refuse before drawing anything, so a refusal leaves the folder as it was.
    let planned = [
        "original-hillshade.png",
        "reconstructed-hillshade.png",
        "error.png",
    ]
    .into_iter()
    .chain(opt.odtl.as_ref().map(|_| "points.png"));
    for file in planned {
        files::refuse_existing(&dir.join(file), opt.force)?;
    }
    let name = |p: &Path| {
        p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    // Three times vertical exaggeration: at 1x most DEMs shade almost flat grey.
    let shade = |g: &Grid| odetlap::terrain::hillshade(g, sp, 315.0, 45.0, EXAGGERATION);
    let shade_a = shade(a);
    let mut out = Vec::new();
    let mut put = |file: &str, png: Vec<u8>| -> Result<()> {
        let path = dir.join(file);
        files::write_atomic(&path, &png, opt.force)?;
        out.push(path);
        Ok(())
    };
    put(
        "original-hillshade.png",
        render::hillshade_png(
            &shade_a,
            &format!("{} (original), hillshade, z \u{d7}3", name(&opt.original)),
            &[],
        )?,
    )?;
    put(
        "reconstructed-hillshade.png",
        render::hillshade_png(
            &shade(b),
            &format!(
                "{} (reconstruction), hillshade, z \u{d7}3",
                name(&opt.reconstructed)
            ),
            &[],
        )?,
    )?;
    put(
        "error.png",
        render::error_png(a, b, "reconstruction minus original", "m")?,
    )?;
    if let Some(odtl) = &opt.odtl {
        let bytes = files::read_bytes(odtl)?;
        let limits = odetlap::DecodeLimits::default();
        let read = |bytes: &[u8]| -> odetlap::Result<_> {
            Ok((
                odetlap::read_header(bytes, &limits)?,
                odetlap::node_cells(bytes, &limits)?,
            ))
        };
        let (header, points) =
            read(&bytes).with_context(|| format!("reading {}", odtl.display()))?;
        if (header.rows, header.cols) != (a.rows(), a.cols()) {
            bail!(
                "{} is {}x{} but {} is {}x{}",
                odtl.display(),
                header.rows,
                header.cols,
                opt.original.display(),
                a.rows(),
                a.cols()
            );
        }
        let cells: Vec<(usize, usize)> = points
            .iter()
            .map(|&i| (i / header.cols, i % header.cols))
            .collect();
        put(
            "points.png",
            render::hillshade_png(
                &shade_a,
                &format!("{}: {} stored points", name(odtl), cells.len()),
                &cells,
            )?,
        )?;
    }
    Ok(out)
}
