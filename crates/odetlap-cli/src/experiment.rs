//! `odetlap experiment WHAT DEM...`: the paper's experiments on any set of DEMs, printed as
//! a table and written as CSV (`--csv`). Plots are not drawn yet.
//!
//! - `table1`: forbidden zone on and off (300 initial points, 50 per iteration, 14
//!   iterations, zone 5).
//! - `table2`: the default configuration with a TIN start: RMS, mean, max, XY bytes, Z
//!   bytes, total, ratio.
//! - `table3`: the first approximation of each initial strategy at 16 to 2400 points
//!   (the paper's Table 3 and Figure 8).
//! - `fig7`: bytes of the five point schemes for the default 1000-point set, and bzip2 on
//!   the raw point matrix.
//! - `fig9`: mean and max error against total points (10 TIN points, then 1 per iteration).

use crate::files;
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use odetlap::{codec, CompressConfig, Grid, InitialSelection, PointScheme, RasterMeta};
use std::path::PathBuf;

/// The experiments.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq)]
pub enum What {
    /// Forbidden zone on and off.
    Table1,
    /// Default configuration, TIN start.
    Table2,
    /// First approximation of each initial strategy against point count.
    Table3,
    /// Bytes of the five point schemes and of bzip2 on the raw matrix.
    Fig7,
    /// Error against total points, one point per iteration.
    Fig9,
}

/// Flags of `experiment`.
#[derive(Args, Debug)]
pub struct ExperimentOpt {
    /// Which experiment.
    #[arg(value_enum)]
    pub what: What,
    /// The DEMs.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Also write the table as CSV to this file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Point counts of table3.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "16,64,128,160,320,480,640,800,960,1120,1280,1440,1600,2400"
    )]
    pub counts: Vec<usize>,
    /// Total points of fig9.
    #[arg(long, default_value_t = 1000)]
    pub fig9_points: usize,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

/// A table: header and rows of cells, printed aligned and written as CSV.
struct Table {
    header: Vec<&'static str>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn print(&self) {
        let widths: Vec<usize> = (0..self.header.len())
            .map(|i| {
                self.rows
                    .iter()
                    .map(|r| r[i].len())
                    .chain([self.header[i].len()])
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let line = |cells: Vec<&str>| {
            let parts: Vec<String> = cells
                .iter()
                .zip(&widths)
                .map(|(c, w)| format!("{c:>w$}"))
                .collect();
            println!("{}", parts.join("  "));
        };
        line(self.header.clone());
        for r in &self.rows {
            line(r.iter().map(String::as_str).collect());
        }
    }
    fn csv(&self) -> String {
        let mut s = self.header.join(",") + "\n";
        for r in &self.rows {
            s += &(r.join(",") + "\n");
        }
        s
    }
}

fn f(v: f64) -> String {
    format!("{v:.3}")
}

/// The library's loop, quietly.
fn run(grid: &Grid, meta: &RasterMeta, config: &CompressConfig) -> Result<odetlap::Refinement> {
    let z_step = config.z_step_for(meta.sample_type);
    Ok(odetlap::refine(
        grid,
        meta.sample_type,
        config,
        z_step,
        &mut |_| {},
    )?)
}

fn strategies() -> [(&'static str, InitialSelection); 6] {
    [
        ("random", InitialSelection::Random),
        ("tin", InitialSelection::Tin),
        ("tin-bfs", InitialSelection::TinBreadthFirst),
        ("vix", InitialSelection::Visibility),
        ("lsc", InitialSelection::LevelSets { slice: None }),
        ("grid", InitialSelection::Lattice),
    ]
}

pub fn run_experiment(opt: ExperimentOpt) -> Result<()> {
    let dems: Vec<(String, odetlap_raster::Raster)> = opt
        .inputs
        .iter()
        .map(|p| {
            let name = p.file_name().map_or_else(
                || p.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
            files::read_raster(p).map(|r| (name, r))
        })
        .collect::<Result<_>>()?;
    let runs = dems.len()
        * match opt.what {
            What::Table1 => 2,
            What::Table3 => strategies().len() * opt.counts.len(),
            _ => 1,
        };
    let bar = ProgressBar::new(runs as u64);
    bar.set_draw_target(if opt.quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    });
    bar.set_style(
        ProgressStyle::with_template(
            "[{elapsed_precise}] {bar:30} {pos}/{len} runs  {msg}  eta {eta}",
        )
        .expect("valid template"),
    );
    let mut table = Table {
        header: Vec::new(),
        rows: Vec::new(),
    };
    for (name, raster) in &dems {
        let (grid, meta) = (&raster.grid, &raster.meta);
        bar.set_message(name.clone());
        let ctx = || name.to_string();
        match opt.what {
            What::Table1 => {
                table.header = vec![
                    "dem",
                    "forbidden_zone",
                    "points",
                    "rms",
                    "mean_abs",
                    "max_abs",
                ];
                for zone in [5, 0] {
                    let c = CompressConfig::default()
                        .with_initial_points(300)
                        .with_per_iteration(50)
                        .with_iterations(14)
                        .with_forbidden_zone(zone);
                    let r = run(grid, meta, &c).with_context(ctx)?;
                    let s = r.history.last().expect("one solve at least").stats;
                    table.rows.push(vec![
                        name.clone(),
                        zone.to_string(),
                        r.points.len().to_string(),
                        f(s.rms),
                        f(s.mean_abs),
                        f(s.max_abs),
                    ]);
                    bar.inc(1);
                }
            }
            What::Table2 => {
                table.header = vec![
                    "dem",
                    "range",
                    "rms",
                    "mean_abs",
                    "max_abs",
                    "xy_bytes",
                    "z_bytes",
                    "total_bytes",
                    "ratio",
                ];
                let mut c = CompressConfig::default();
                c.initial = InitialSelection::Tin;
                let out = odetlap::compress(grid, meta, &c, &mut |_| {}).with_context(ctx)?;
                let info = odetlap::inspect(&out.bytes)?;
                let (lo, hi) = grid.range().unwrap_or((0.0, 0.0));
                let s = out.stats;
                table.rows.push(vec![
                    name.clone(),
                    format!("{}", hi - lo),
                    f(s.rms),
                    f(s.mean_abs),
                    f(s.max_abs),
                    info.point_split.0.to_string(),
                    info.point_split.1.to_string(),
                    out.bytes.len().to_string(),
                    format!("{:.1}", (grid.len() * 2) as f64 / out.bytes.len() as f64),
                ]);
                bar.inc(1);
            }
            What::Table3 => {
                table.header = vec!["dem", "strategy", "points", "rms", "mean_abs", "max_abs"];
                for (label, how) in strategies() {
                    for &n in &opt.counts {
                        if n > grid.valid_count() {
                            bar.inc(1);
                            continue;
                        }
                        let mut c = CompressConfig::default()
                            .with_initial_points(n)
                            .with_iterations(0);
                        c.initial = how;
                        let r = run(grid, meta, &c).with_context(ctx)?;
                        let s = r.history[0].stats;
                        table.rows.push(vec![
                            name.clone(),
                            label.into(),
                            n.to_string(),
                            f(s.rms),
                            f(s.mean_abs),
                            f(s.max_abs),
                        ]);
                        bar.inc(1);
                    }
                }
            }
            What::Fig7 => {
                table.header = vec![
                    "dem",
                    "points",
                    "raw_bzip2",
                    "scheme1",
                    "scheme2",
                    "scheme3",
                    "scheme4",
                    "scheme5",
                ];
                let r = run(grid, meta, &CompressConfig::default()).with_context(ctx)?;
                let mut row = vec![
                    name.clone(),
                    r.points.len().to_string(),
                    codec::raw_matrix_bytes(&r.points, &r.order, grid.cols()).to_string(),
                ];
                row.extend(
                    PointScheme::ALL
                        .iter()
                        .map(|&s| codec::point_stream_bytes(&r.points, grid.cols(), s).to_string()),
                );
                table.rows.push(row);
                bar.inc(1);
            }
            What::Fig9 => {
                table.header = vec!["dem", "points", "rms", "mean_abs", "max_abs"];
                let mut c = CompressConfig::default()
                    .with_initial_points(10)
                    .with_per_iteration(1)
                    .with_points(opt.fig9_points.min(grid.valid_count()));
                c.initial = InitialSelection::Tin;
                let r = run(grid, meta, &c).with_context(ctx)?;
                for h in &r.history {
                    table.rows.push(vec![
                        name.clone(),
                        h.points.to_string(),
                        f(h.stats.rms),
                        f(h.stats.mean_abs),
                        f(h.stats.max_abs),
                    ]);
                }
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();
    if opt.what == What::Fig9 && table.rows.len() > 40 {
        // The whole curve goes to the CSV; print every 50th point.
        let shown = Table {
            header: table.header.clone(),
            rows: table
                .rows
                .iter()
                .filter(|r| r[1].parse::<usize>().is_ok_and(|p| p % 50 == 0 || p == 10))
                .cloned()
                .collect(),
        };
        shown.print();
    } else {
        table.print();
    }
    if let Some(path) = &opt.csv {
        files::write_atomic(path, table.csv().as_bytes(), true)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
