//! `odetlap experiment WHAT DEM...`: the paper's experiments on any set of DEMs, printed as
//! a table, written as CSV (`--csv`) and drawn as a PNG chart (`--png`).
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

use crate::files::{self, stem as short_name};
use crate::render::{self, Panel, Series};
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use odetlap::research::{InitialSelection, PointScheme};
use odetlap::{CompressConfig, Grid, RasterMeta};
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
    #[arg(required_unless_present = "from_csv")]
    pub inputs: Vec<PathBuf>,
    /// Do not run: read the table from a CSV this experiment wrote (to draw it with --png).
    #[arg(long, value_name = "FILE", conflicts_with = "inputs")]
    pub from_csv: Option<PathBuf>,
    /// Also write the table as CSV to this file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Also draw the results as a PNG chart in this file.
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
    /// Overwrite existing --csv and --png files.
    #[arg(short, long)]
    pub force: bool,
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
    /// A table this tool wrote as CSV for `what` (the header must match).
    fn parse(text: &str, what: What) -> Result<Table> {
        let mut lines = text.lines();
        let first = lines.next().unwrap_or_default();
        let header = header_of(what);
        if first != header.join(",") {
            anyhow::bail!(
                "not a {what:?} table: the header should be {}",
                header.join(",")
            );
        }
        let rows: Vec<Vec<String>> = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        if let Some((i, r)) = rows
            .iter()
            .enumerate()
            .find(|(_, r)| r.len() != header.len())
        {
            anyhow::bail!("row {} has {} fields, not {}", i + 2, r.len(), header.len());
        }
        Ok(Table { header, rows })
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
fn run(
    grid: &Grid,
    meta: &RasterMeta,
    config: &CompressConfig,
) -> Result<odetlap::research::Refinement> {
    let z_step = config.z_step_for(meta.sample_type);
    Ok(odetlap::research::refine(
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
    // Refuse before the (long) runs, not after.
    for out in opt.csv.iter().chain(&opt.png) {
        for input in &opt.inputs {
            files::check_output(out, input, opt.force)?;
        }
    }
    if let Some(csv) = &opt.from_csv {
        let text =
            std::fs::read_to_string(csv).with_context(|| format!("reading {}", csv.display()))?;
        let table =
            Table::parse(&text, opt.what).with_context(|| format!("reading {}", csv.display()))?;
        return finish(&opt, table);
    }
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
        header: header_of(opt.what),
        rows: Vec::new(),
    };
    for (name, raster) in &dems {
        let (grid, meta) = (&raster.grid, &raster.meta);
        bar.set_message(name.clone());
        let ctx = || name.to_string();
        match opt.what {
            What::Table1 => {
                for zone in [5, 0] {
                    let c = CompressConfig::paper()
                        .with_initial_points(300)?
                        .with_per_iteration(50)?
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
                let c = CompressConfig::paper().with_initial(InitialSelection::Tin)?;
                let out =
                    odetlap::research::compress(grid, meta, &c, &mut |_| {}).with_context(ctx)?;
                let info = odetlap::inspect(&out.bytes)?;
                let split = info
                    .research
                    .and_then(|r| r.point_split)
                    .unwrap_or_default();
                let (lo, hi) = grid.range().unwrap_or((0.0, 0.0));
                let s = out.stats;
                table.rows.push(vec![
                    name.clone(),
                    format!("{}", hi - lo),
                    f(s.rms),
                    f(s.mean_abs),
                    f(s.max_abs),
                    split.0.to_string(),
                    split.1.to_string(),
                    out.bytes.len().to_string(),
                    format!("{:.1}", (grid.len() * 2) as f64 / out.bytes.len() as f64),
                ]);
                bar.inc(1);
            }
            What::Table3 => {
                for (label, how) in strategies() {
                    for &n in &opt.counts {
                        if n > grid.valid_count() {
                            bar.inc(1);
                            continue;
                        }
                        let c = CompressConfig::paper()
                            .with_initial_points(n)?
                            .with_iterations(0)
                            .with_initial(how)?;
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
                let r = run(grid, meta, &CompressConfig::paper()).with_context(ctx)?;
                let mut row = vec![
                    name.clone(),
                    r.points.len().to_string(),
                    odetlap::research::raw_matrix_bytes(&r.points, &r.order, grid.cols())
                        .to_string(),
                ];
                row.extend(PointScheme::ALL.iter().map(|&s| {
                    odetlap::research::point_stream_bytes(&r.points, grid.cols(), s).to_string()
                }));
                table.rows.push(row);
                bar.inc(1);
            }
            What::Fig9 => {
                let c = CompressConfig::paper()
                    .with_initial_points(10)?
                    .with_per_iteration(1)?
                    .with_points(opt.fig9_points.min(grid.valid_count()))?
                    .with_initial(InitialSelection::Tin)?;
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
    finish(&opt, table)
}

/// Prints the table and writes the files asked for.
fn finish(opt: &ExperimentOpt, table: Table) -> Result<()> {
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
        files::write_atomic(path, table.csv().as_bytes(), opt.force)?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &opt.png {
        let (title, panels) = chart(opt.what, &table);
        files::write_atomic(path, &render::chart_png(&title, &panels)?, opt.force)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// The chart of an experiment, from its table.
fn chart(what: What, table: &Table) -> (String, Vec<Panel>) {
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    // The DEMs in the order of the table.
    let mut dems: Vec<String> = Vec::new();
    for r in &table.rows {
        if !dems.contains(&r[0]) {
            dems.push(r[0].clone());
        }
    }
    let names: Vec<String> = dems.iter().map(|n| short_name(n)).collect();
    // One value per DEM, from the rows that `pick` accepts.
    let per_dem = |col: usize, pick: &dyn Fn(&Vec<String>) -> bool| -> Vec<(f64, f64)> {
        dems.iter()
            .enumerate()
            .filter_map(|(i, d)| {
                rows_of(table, d)
                    .find(|r| pick(r))
                    .map(|r| (i as f64, num(&r[col])))
            })
            .collect()
    };
    let series = |name: &str, points: Vec<(f64, f64)>| Series {
        name: name.into(),
        points,
    };
    let panel =
        |title: &str, x: &str, y: &str, series: Vec<Series>, cats: Option<Vec<String>>| Panel {
            title: title.into(),
            x_label: x.into(),
            y_label: y.into(),
            series,
            categories: cats,
        };
    match what {
        What::Table1 => {
            let zone = |z: &'static str| move |r: &Vec<String>| r[1] == z;
            let p = |col: usize, what: &str| {
                panel(
                    &format!("{what} error after 14 iterations"),
                    "DEM",
                    "metres",
                    vec![
                        series("forbidden zone 5", per_dem(col, &zone("5"))),
                        series("no forbidden zone", per_dem(col, &zone("0"))),
                    ],
                    Some(names.clone()),
                )
            };
            (
                "Table 1: forbidden zone on and off (300 + 14 x 50 points)".into(),
                vec![p(4, "mean"), p(5, "max")],
            )
        }
        What::Table2 => {
            let all = |_: &Vec<String>| true;
            (
                "Table 2: default configuration, TIN start, 1000 points".into(),
                vec![
                    panel(
                        "error",
                        "DEM",
                        "metres",
                        vec![
                            series("RMS", per_dem(2, &all)),
                            series("mean", per_dem(3, &all)),
                            series("max", per_dem(4, &all)),
                        ],
                        Some(names.clone()),
                    ),
                    panel(
                        "size",
                        "DEM",
                        "bytes",
                        vec![
                            series("XY", per_dem(5, &all)),
                            series("Z", per_dem(6, &all)),
                            series("file", per_dem(7, &all)),
                        ],
                        Some(names.clone()),
                    ),
                ],
            )
        }
        What::Table3 => {
            let panels = dems
                .iter()
                .map(|d| {
                    let lines = strategies()
                        .iter()
                        .map(|(label, _)| {
                            let pts = rows_of(table, d)
                                .filter(|r| r[1] == *label)
                                .map(|r| (num(&r[2]), num(&r[3])))
                                .collect();
                            series(label, pts)
                        })
                        .collect();
                    panel(&short_name(d), "points", "RMS error (m)", lines, None)
                })
                .collect();
            (
                "Table 3 / Figure 8: first approximation of each initial strategy".into(),
                panels,
            )
        }
        What::Fig7 => {
            let cats: Vec<String> = ["raw bzip2", "1", "2", "3", "4", "5"]
                .map(String::from)
                .to_vec();
            let lines = dems
                .iter()
                .map(|d| {
                    let pts = rows_of(table, d)
                        .next()
                        .map(|r| (0..6).map(|k| (k as f64, num(&r[2 + k]))).collect())
                        .unwrap_or_default();
                    series(&short_name(d), pts)
                })
                .collect();
            (
                "Figure 7: bytes of the 1000-point set by encoding scheme".into(),
                vec![panel("", "scheme", "bytes", lines, Some(cats))],
            )
        }
        What::Fig9 => {
            let panels = dems
                .iter()
                .map(|d| {
                    let col = |k: usize| {
                        rows_of(table, d)
                            .map(|r| (num(&r[1]), num(&r[k])))
                            .collect::<Vec<_>>()
                    };
                    panel(
                        &short_name(d),
                        "points",
                        "error (m)",
                        vec![series("mean", col(3)), series("max", col(4))],
                        None,
                    )
                })
                .collect();
            (
                "Figure 9: error against points (10 TIN points, then 1 per iteration)".into(),
                panels,
            )
        }
    }
}

/// The CSV columns of each experiment.
fn header_of(what: What) -> Vec<&'static str> {
    match what {
        What::Table1 => vec![
            "dem",
            "forbidden_zone",
            "points",
            "rms",
            "mean_abs",
            "max_abs",
        ],
        What::Table2 => vec![
            "dem",
            "range",
            "rms",
            "mean_abs",
            "max_abs",
            "xy_bytes",
            "z_bytes",
            "total_bytes",
            "ratio",
        ],
        What::Table3 => vec!["dem", "strategy", "points", "rms", "mean_abs", "max_abs"],
        What::Fig7 => vec![
            "dem",
            "points",
            "raw_bzip2",
            "scheme1",
            "scheme2",
            "scheme3",
            "scheme4",
            "scheme5",
        ],
        What::Fig9 => vec!["dem", "points", "rms", "mean_abs", "max_abs"],
    }
}

/// The rows of one DEM.
fn rows_of<'a>(table: &'a Table, dem: &'a str) -> impl Iterator<Item = &'a Vec<String>> + 'a {
    table.rows.iter().filter(move |r| r[0] == dem)
}
