//! `odetlap bench rd DEM... --bytes 1500,2750,...`: the rate–distortion sweep under byte
//! budgets of the method `compress --bytes` takes (the lattice method unless the flags ask
//! for another), beside the peer codecs measured by `shared/tools/peers.py`, as a table,
//! a CSV and a chart.

use crate::config_opt::ConfigOpt;
use crate::files::{self, stem};
use crate::render::{self, Panel, Series};
use anyhow::{bail, Context, Result};
use clap::Args;
use odetlap::DecodeLimits;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Flags of `bench rd`.
#[derive(Args, Debug)]
pub struct RdOpt {
    /// DEMs to sweep.
    #[arg(required_unless_present = "from_csv")]
    pub inputs: Vec<PathBuf>,
    /// Redraw the chart from a CSV this command wrote, without compressing.
    #[arg(long, value_name = "CSV", conflicts_with = "inputs")]
    pub from_csv: Option<PathBuf>,
    /// Byte budgets, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1500,2750,5000,10000,20000"
    )]
    pub bytes: Vec<usize>,
    /// Write the table as CSV here.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Draw RMS and max error against bytes, one pair of panels per DEM, here (PNG).
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
    /// A CSV of `peers.py --targets-bytes` for the same DEMs: its codecs are printed and
    /// drawn beside ours.
    #[arg(long, value_name = "CSV")]
    pub peers: Option<PathBuf>,
    /// Decompressions to time per file (the fastest is reported).
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub config: ConfigOpt,
}

/// One peer measurement at a byte target.
#[derive(Debug, Clone)]
struct Peer {
    dem: String,
    target: usize,
    codec: String,
    bytes: usize,
    rms: f64,
    max: f64,
}

/// Splits one CSV line, honouring double quotes.
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(ch) = chars.next() {
        match ch {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(ch),
        }
    }
    out.push(cur);
    out
}

fn read_peers(path: &Path) -> Result<Vec<Peer>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = split_csv(lines.next().unwrap_or_default());
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: no column {name:?}", path.display()))
    };
    let (dem, mode, target, codec, bytes, rms, max, status) = (
        col("dem")?,
        col("mode")?,
        col("target")?,
        col("codec")?,
        col("bytes")?,
        col("rms")?,
        col("max_abs")?,
        col("status")?,
    );
    let mut out = Vec::new();
    for line in lines {
        let f = split_csv(line);
        if f.len() < header.len() || f[mode] != "bytes" || f[status] != "ok" {
            continue;
        }
        let num = |i: usize| f[i].parse::<f64>().ok();
        if let (Some(t), Some(b), Some(r), Some(m)) = (num(target), num(bytes), num(rms), num(max))
        {
            out.push(Peer {
                dem: stem(&f[dem]),
                target: t as usize,
                codec: f[codec].clone(),
                bytes: b as usize,
                rms: r,
                max: m,
            });
        }
    }
    Ok(out)
}

pub fn run(opt: RdOpt) -> Result<()> {
    if opt.bytes.is_empty() || opt.bytes.contains(&0) {
        bail!("--bytes needs budgets above 0");
    }
    for p in [&opt.csv, &opt.png].into_iter().flatten() {
        files::refuse_existing(p, opt.force)?;
    }
    let peers = match &opt.peers {
        Some(p) => read_peers(p)?,
        None => Vec::new(),
    };
    println!(
        "{:<12} {:>7} {:>7} {:>8} {:>8} {:>7} {:>8} {:>8}   {:<26} {:<26}",
        "DEM",
        "target",
        "bytes",
        "RMS",
        "mean",
        "max",
        "enc. s",
        "dec. s",
        "best peer RMS",
        "best peer max"
    );
    let mut csv = String::from("dem,target,bytes,rms,mean_abs,max_abs,encode_s,decode_s\n");
    let mut ours: Vec<(String, usize, usize, f64, f64)> = Vec::new();
    if let Some(p) = &opt.from_csv {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        for (i, line) in text.lines().enumerate().skip(1) {
            let f = split_csv(line);
            let bad = || {
                anyhow::anyhow!(
                    "{} line {}: expected dem,target,bytes,rms,mean_abs,max_abs,...",
                    p.display(),
                    i + 1
                )
            };
            if f.len() < 6 {
                return Err(bad());
            }
            let num = |k: usize| f[k].parse::<f64>().map_err(|_| bad());
            ours.push((
                f[0].clone(),
                num(1)? as usize,
                num(2)? as usize,
                num(3)?,
                num(5)?,
            ));
        }
    }
    // The method of the files swept (for the chart's title).
    let mut method: Option<&str> = None;
    for path in &opt.inputs {
        let raster = files::read_raster(path)?;
        let name = stem(&path.display().to_string());
        for &target in &opt.bytes {
            // As `compress --bytes` reads the flags.
            let config = opt.config.to_config_with(Some(target))?;
            method = Some(method_name(config.method()));
            let t = Instant::now();
            let out = odetlap::research::compress(&raster.grid, &raster.meta, &config, &mut |_| {})
                .with_context(|| format!("compressing {name} to {target} bytes"))?;
            let encode_s = t.elapsed().as_secs_f64();
            let mut decode_s = f64::INFINITY;
            for _ in 0..opt.repeat.max(1) {
                let t = Instant::now();
                std::hint::black_box(odetlap::research::decompress(
                    &out.bytes,
                    &DecodeLimits::NONE,
                )?);
                decode_s = decode_s.min(t.elapsed().as_secs_f64());
            }
            let s = &out.stats;
            let at: Vec<&Peer> = peers
                .iter()
                .filter(|p| p.dem == name && p.target == target)
                .collect();
            let best = |key: fn(&Peer) -> f64, ours: f64| -> String {
                at.iter()
                    .min_by(|a, b| key(a).total_cmp(&key(b)))
                    .map_or("-".into(), |p| {
                        format!("{:.2} {} (x{:.2})", key(p), p.codec, ours / key(p))
                    })
            };
            println!(
                "{:<12} {:>7} {:>7} {:>8.3} {:>8.3} {:>7.1} {:>8.2} {:>8.3}   {:<26} {:<26}",
                name,
                target,
                out.bytes.len(),
                s.rms,
                s.mean_abs,
                s.max_abs,
                encode_s,
                decode_s,
                best(|p| p.rms, s.rms),
                best(|p| p.max, s.max_abs)
            );
            csv.push_str(&format!(
                "{name},{target},{},{:.4},{:.4},{:.4},{encode_s:.3},{decode_s:.4}\n",
                out.bytes.len(),
                s.rms,
                s.mean_abs,
                s.max_abs
            ));
            ours.push((name.clone(), target, out.bytes.len(), s.rms, s.max_abs));
        }
    }
    println!("(x: our error over the best peer's at the same byte target)");
    if let Some(p) = &opt.csv {
        files::write_atomic(p, csv.as_bytes(), opt.force)?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &opt.png {
        let mut panels = Vec::new();
        let mut dems: Vec<String> = Vec::new();
        for o in &ours {
            if !dems.contains(&o.0) {
                dems.push(o.0.clone());
            }
        }
        if !peers.is_empty() {
            // Our error over the best peer's at each target, one line per DEM.
            for (label, max) in [("RMS", false), ("max error", true)] {
                let series = dems
                    .iter()
                    .map(|dem| Series {
                        name: dem.clone(),
                        points: ours
                            .iter()
                            .filter(|o| &o.0 == dem)
                            .filter_map(|o| {
                                let best = peers
                                    .iter()
                                    .filter(|q| &q.dem == dem && q.target == o.1)
                                    .map(|q| if max { q.max } else { q.rms })
                                    .fold(f64::INFINITY, f64::min);
                                let ours = if max { o.4 } else { o.3 };
                                best.is_finite().then(|| (o.1 as f64 / 1000.0, ours / best))
                            })
                            .collect(),
                    })
                    .collect();
                panels.push(Panel {
                    title: format!("{label}: odetlap / best peer at each budget"),
                    x_label: "byte budget (KB)".into(),
                    y_label: "ratio (below 1: odetlap better)".into(),
                    series,
                    categories: None,
                });
            }
        }
        for dem in &dems {
            for (label, pick_ours, pick_peer) in
                [("RMS", 3usize, false), ("max error", 4usize, true)]
            {
                let mut series = vec![Series {
                    name: "odetlap".into(),
                    points: ours
                        .iter()
                        .filter(|o| &o.0 == dem)
                        .map(|o| (o.2 as f64 / 1000.0, if pick_ours == 3 { o.3 } else { o.4 }))
                        .collect(),
                }];
                let mut codecs: Vec<String> = Vec::new();
                for q in peers.iter().filter(|q| &q.dem == dem) {
                    if !codecs.contains(&q.codec) {
                        codecs.push(q.codec.clone());
                    }
                }
                let our_top = series[0].points.iter().map(|p| p.1).fold(0.0, f64::max);
                for c in codecs.iter() {
                    let mut pts: Vec<(f64, f64)> = peers
                        .iter()
                        .filter(|q| &q.dem == dem && &q.codec == c)
                        .map(|q| {
                            (
                                q.bytes as f64 / 1000.0,
                                if pick_peer { q.max } else { q.rms },
                            )
                        })
                        .collect();
                    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                    // A codec far off the others would flatten every other line.
                    if series.len() >= 8 || pts.iter().any(|p| p.1 > 2.5 * our_top) {
                        continue;
                    }
                    series.push(Series {
                        name: c.clone(),
                        points: pts,
                    });
                }
                panels.push(Panel {
                    title: format!("{dem}: {label}"),
                    x_label: "file size (KB)".into(),
                    y_label: format!("{label} (m)"),
                    series,
                    categories: None,
                });
            }
        }
        let png = render::chart_png(
            &format!(
                "Rate-distortion: odetlap{} and peer codecs (peers over 2.5x our largest error not drawn)",
                method.map_or(String::new(), |m| format!(" ({m})"))
            ),
            &panels,
        )?;
        files::write_atomic(p, &png, opt.force)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// The method's name as `--method` spells it.
fn method_name(m: odetlap::Method) -> &'static str {
    match m {
        odetlap::Method::Paper => "paper",
        odetlap::Method::Fitted(_) => "fitted",
        odetlap::Method::Lattice(_) => "lattice",
        _ => "another method",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_keep_quoted_commas() {
        assert_eq!(
            split_csv(r#"a,"b, c",d"#),
            vec!["a".to_string(), "b, c".into(), "d".into()]
        );
        assert_eq!(split_csv(r#""x ""q""""#), vec![r#"x "q""#.to_string()]);
    }
}
