//! `odetlap info FILE.odtl`.

use crate::files;
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

/// Flags of `info`.
#[derive(Args, Debug)]
pub struct InfoOpt {
    /// The .odtl file.
    pub input: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(opt: InfoOpt) -> Result<()> {
    let bytes = files::read_bytes(&opt.input)?;
    let info =
        odetlap::inspect(&bytes).with_context(|| format!("reading {}", opt.input.display()))?;
    let h = &info.header;
    let cells = h.rows * h.cols;
    let format = match h.format {
        (0, v) => format!("research container {v} (not the .odtl format)"),
        (major, minor) => format!("{major}.{minor}"),
    };
    let layers = h.layers.names();
    let (z_step, scheme, point_split) = research_fields(&info);
    let m = &info.metadata;
    let encoder = m.encoder.map(|(a, b, c)| format!("odetlap {a}.{b}.{c}"));
    if opt.json {
        let sections: serde_json::Map<String, serde_json::Value> = info
            .sections
            .iter()
            .map(|(t, n)| (t.clone(), serde_json::json!(n)))
            .collect();
        let v = serde_json::json!({
            "file": opt.input.display().to_string(),
            "format_version": format,
            "method": h.method.name(),
            "layers": layers,
            "rows": h.rows,
            "cols": h.cols,
            "sample_type": h.sample_type.name(),
            "nodata": h.nodata,
            "points": h.points,
            "nodes": info.nodes,
            "r": h.r,
            "z_step": z_step,
            "scheme": scheme,
            "georef_tags": info.georef_tags,
            "section_bytes": sections,
            "xy_bytes_alone": point_split.map(|s| s.0),
            "z_bytes_alone": point_split.map(|s| s.1),
            "total_bytes": info.total_bytes,
            "lattice": info.lattice.iter().map(|(sr, sc, step)| serde_json::json!({"spacing_rows": sr, "spacing_cols": sc, "value_step": step})).collect::<Vec<_>>(),
            "tiles": info.tiles.map(|(t, n)| serde_json::json!({"count": n, "size": t.size(), "margin": t.margin()})),
            "ratio": (cells * 2) as f64 / info.total_bytes as f64,
            "metadata": {
                "encoder": encoder,
                "effort": m.effort,
                "max_error_asked": m.max_error_asked,
                "max_rms_asked": m.max_rms_asked,
                "max_error": m.max_error,
                "rms": m.rms,
                "tags": m.tags.iter().map(|(k, v)| serde_json::json!([k, v])).collect::<Vec<_>>(),
            },
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("file        {}", opt.input.display());
        println!("format      .odtl {format}, method {}", h.method.name());
        if !layers.is_empty() {
            println!("layers      {}", layers.join(", "));
        }
        println!("grid        {}x{} {}", h.rows, h.cols, h.sample_type.name());
        match h.nodata {
            Some(nd) => println!("nodata      {nd}"),
            None => println!("nodata      none"),
        }
        println!("points      {}", h.points);
        if let (Some(z), Some(s), Some(_)) = (z_step, scheme, point_split) {
            println!("parameters  R = {}, z step = {z}, point scheme {s}", h.r);
        } else if let [(sr, sc, step)] = info.lattice[..] {
            println!(
                "parameters  R = {}, lattice every {sr}x{sc} cells, values in steps of {step}",
                h.r
            );
        } else if !info.lattice.is_empty() {
            let spacing = |f: fn(&(usize, usize, f64)) -> usize| {
                let s = info.lattice.iter().map(f);
                (s.clone().min().unwrap_or(0), s.max().unwrap_or(0))
            };
            let (lo, hi) = spacing(|t| t.0.min(t.1));
            let steps = info.lattice.iter().map(|t| t.2);
            let (qlo, qhi) = (
                steps.clone().fold(f64::INFINITY, f64::min),
                steps.fold(0.0, f64::max),
            );
            println!(
                "parameters  R = {}, {} lattices every {lo} to {} cells, values in steps of {qlo} to {qhi}",
                h.r,
                info.lattice.len(),
                spacing(|t| t.0.max(t.1)).1.max(hi)
            );
        } else {
            println!(
                "parameters  R = {}, fitted values in steps of {}",
                h.r,
                z_step.unwrap_or(1.0)
            );
        }
        println!("georef      {} tags", info.georef_tags);
        if let Some(e) = &encoder {
            println!("encoder     {e}");
        }
        if let Some(e) = m.effort {
            println!("effort      {e} (of 1-9)");
        }
        let asked: Vec<String> = [
            m.max_error_asked.map(|e| format!("every cell within {e}")),
            m.max_rms_asked.map(|r| format!("RMS at most {r}")),
        ]
        .into_iter()
        .flatten()
        .collect();
        if !asked.is_empty() {
            println!("asked       {}", asked.join(", "));
        }
        if let (Some(max), Some(rms)) = (m.max_error, m.rms) {
            println!(
                "measured    max error {max}, RMS {rms} (by the encoder, on every valid cell)"
            );
        }
        for (k, v) in &m.tags {
            println!("tag         {k} = {v}");
        }
        if let Some((t, n)) = info.tiles {
            println!(
                "tiles       {n}, cores of about {} cells a side, margin {}",
                t.size(),
                t.margin()
            );
        }
        for (tag, n) in &info.sections {
            println!("section     {tag}  {n} bytes");
        }
        if let Some((xy, z)) = point_split {
            println!("points      positions {xy} bytes, values {z} bytes (each compressed alone)");
        }
        println!(
            "total       {} bytes (ratio {:.1}:1 against 2 bytes a cell)",
            info.total_bytes,
            (cells * 2) as f64 / info.total_bytes as f64
        );
    }
    Ok(())
}

/// A research container's z step, point scheme and point-stream split (none for `.odtl`
/// files, and in a build without the `research` feature).
fn research_fields(info: &odetlap::FileInfo) -> (Option<f64>, Option<u8>, Option<(usize, usize)>) {
    #[cfg(feature = "research")]
    if let Some(r) = &info.research {
        return (
            Some(r.header.z_step),
            Some(r.header.scheme.number()),
            r.point_split,
        );
    }
    let _ = info;
    (None, None, None)
}
