//! `odetlap grid`: a raster from scattered XYZ points and contour polylines (paper 3.1),
//! and `odetlap grid --figure2 DIR`, the paper's Figure 2.

use crate::{files, render};
use anyhow::{bail, Context, Result};
use clap::Args;
use odetlap::surface::{local_maxima, nested_squares, KnownCells};
use odetlap::{Grid, RasterMeta, SampleType};
use odetlap_raster::{GeoTransform, Raster};
use std::path::{Path, PathBuf};

/// Flags of `grid`.
#[derive(Args, Debug)]
pub struct GridOpt {
    /// Known elevations as points: CSV (or whitespace separated) lines `x,y,z`. A first
    /// line that is not numbers is a header; `#` starts a comment. Repeatable.
    #[arg(long, value_name = "FILE")]
    pub points: Vec<PathBuf>,
    /// Known elevations as polylines (contours): lines `id,x,y,z`; consecutive lines with
    /// the same id are the vertices of one line, rasterized onto every cell it crosses.
    /// Close a contour by repeating its first vertex. Repeatable.
    #[arg(long, value_name = "FILE")]
    pub contours: Vec<PathBuf>,
    /// Take the grid (size, georeferencing, CRS) from this raster; coordinates are in its
    /// CRS.
    #[arg(long, value_name = "RASTER", conflicts_with_all = ["extent", "size"])]
    pub template: Option<PathBuf>,
    /// The grid's outer edges in map coordinates, `XMIN,YMIN,XMAX,YMAX` (needs
    /// --cell-size); the output has no CRS.
    #[arg(
        long,
        value_name = "XMIN,YMIN,XMAX,YMAX",
        value_delimiter = ',',
        allow_negative_numbers = true,
        requires = "cell_size",
        conflicts_with = "size"
    )]
    pub extent: Option<Vec<f64>>,
    /// Cell size of --extent, in map units.
    #[arg(long, value_name = "S", requires = "extent")]
    pub cell_size: Option<f64>,
    /// A grid of ROWSxCOLS cells without georeferencing; coordinates are cell
    /// coordinates: x the column and y the row of a cell centre, from 0 at the top left.
    #[arg(long, value_name = "ROWSxCOLS")]
    pub size: Option<String>,
    /// Smoothness weight R of the Laplacian equations (small: close to the known values;
    /// large: smoother).
    #[arg(long = "r", value_name = "R", default_value_t = 0.01)]
    pub r: f64,
    /// Cell type of the output.
    #[arg(long = "type", value_name = "TYPE", default_value = "float32")]
    pub sample_type: String,
    /// The output raster (.tif, .asc).
    #[arg(short, long, value_name = "FILE", required_unless_present = "figure2")]
    pub output: Option<PathBuf>,
    /// Also draw the surface as a contour plot with the known cells.
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
    /// Reproduce the paper's Figure 2 in this folder: four nested square contours on a
    /// 100x100 grid, solved with R = 0.01, 1 and 10 (rasters, pictures, CSV of the
    /// contours), and print where the maxima are.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["points", "contours", "template", "extent", "size", "output"])]
    pub figure2: Option<PathBuf>,
    /// Overwrite existing outputs.
    #[arg(short, long)]
    pub force: bool,
}

/// The output grid: its shape, how map coordinates become cell coordinates, and the
/// metadata the raster gets.
struct Target {
    rows: usize,
    cols: usize,
    transform: Option<GeoTransform>,
    meta: RasterMeta,
}

impl Target {
    fn from_options(opt: &GridOpt, sample_type: SampleType) -> Result<Target> {
        let mut meta = RasterMeta::new(sample_type);
        if let Some(path) = &opt.template {
            let t = files::read_raster(path)?;
            let gt = GeoTransform::from_meta(&t.meta).with_context(|| {
                format!("{}: the template has no georeferencing", path.display())
            })?;
            if !gt.is_north_up() {
                bail!("{}: rotated grids are not supported", path.display());
            }
            meta.georef = t.meta.georef;
            return Ok(Target {
                rows: t.grid.rows(),
                cols: t.grid.cols(),
                transform: Some(gt),
                meta,
            });
        }
        if let (Some(e), Some(s)) = (&opt.extent, opt.cell_size) {
            let &[x0, y0, x1, y1] = e.as_slice() else {
                bail!("--extent: expected four numbers XMIN,YMIN,XMAX,YMAX");
            };
            if !(s.is_finite() && s > 0.0) {
                bail!("--cell-size {s}: must be positive");
            }
            if !(x1 > x0 && y1 > y0) {
                bail!("--extent {x0},{y0},{x1},{y1}: needs XMIN < XMAX and YMIN < YMAX");
            }
            let cols = ((x1 - x0) / s).round();
            let rows = ((y1 - y0) / s).round();
            if cols < 1.0 || rows < 1.0 || rows * cols > (1u64 << 28) as f64 {
                bail!("--extent and --cell-size give a {rows}x{cols} grid");
            }
            let gt = GeoTransform {
                x0,
                dx: s,
                rx: 0.0,
                y0: y1,
                ry: 0.0,
                dy: -s,
            };
            meta.georef = gt.to_plain_tags();
            return Ok(Target {
                rows: rows as usize,
                cols: cols as usize,
                transform: Some(gt),
                meta,
            });
        }
        if let Some(size) = &opt.size {
            let (rows, cols) = parse_size(size).context("--size")?;
            return Ok(Target {
                rows,
                cols,
                transform: None,
                meta,
            });
        }
        bail!("give the grid: --template RASTER, --extent with --cell-size, or --size ROWSxCOLS")
    }

    fn cell(&self, x: f64, y: f64) -> (f64, f64) {
        match &self.transform {
            Some(gt) => gt.to_cell(x, y),
            None => (x, y),
        }
    }
}

pub(crate) fn parse_size(s: &str) -> Result<(usize, usize)> {
    let parse = || -> Option<(usize, usize)> {
        let (r, c) = s.split_once(['x', 'X'])?;
        Some((r.trim().parse().ok()?, c.trim().parse().ok()?))
    };
    match parse() {
        Some((r, c)) if r > 0 && c > 0 && r.checked_mul(c).is_some_and(|n| n <= 1 << 28) => {
            Ok((r, c))
        }
        _ => bail!("{s:?}: expected ROWSxCOLS (at most 2^28 cells), for example 400x300"),
    }
}

/// The numeric fields of each data line, with its line number.
fn records(text: &str, fields: usize) -> Result<Vec<(usize, Vec<f64>)>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let parts: Vec<&str> = line
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|p| !p.is_empty())
            .collect();
        let nums: Option<Vec<f64>> = parts.iter().map(|p| p.parse::<f64>().ok()).collect();
        match nums {
            Some(v) if v.len() == fields => out.push((i + 1, v)),
            None if out.is_empty() && i == first_data_line(text) => {} // a header
            _ => bail!(
                "line {}: expected {fields} numbers, found {:?}",
                i + 1,
                line
            ),
        }
    }
    Ok(out)
}

/// Index of the first line that is not blank or a comment.
fn first_data_line(text: &str) -> usize {
    text.lines()
        .position(|l| !l.split('#').next().unwrap_or_default().trim().is_empty())
        .unwrap_or(0)
}

pub fn run(opt: GridOpt) -> Result<()> {
    if let Some(dir) = &opt.figure2 {
        return figure2(dir, opt.force);
    }
    let output = opt.output.clone().expect("clap requires --output");
    if opt.points.is_empty() && opt.contours.is_empty() {
        bail!("no known elevations: give --points FILE or --contours FILE");
    }
    if !(opt.r.is_finite() && opt.r > 0.0) {
        bail!("--r {}: must be positive", opt.r);
    }
    let sample_type = SampleType::from_name(&opt.sample_type).with_context(|| {
        format!(
            "--type {:?}: expected int16, uint16, int32, float32 or float64",
            opt.sample_type
        )
    })?;
    let format = files::output_format(&output)?;
    for input in opt.points.iter().chain(&opt.contours).chain(&opt.template) {
        files::check_output(&output, input, opt.force)?;
    }
    let target = Target::from_options(&opt, sample_type)?;
    let mut known = KnownCells::new(target.rows, target.cols)?;
    let (mut n_points, mut n_lines) = (0usize, 0usize);
    for path in &opt.points {
        let text = read_text(path)?;
        for (line, v) in records(&text, 3).with_context(|| path.display().to_string())? {
            let (x, y) = target.cell(v[0], v[1]);
            known
                .add_point(x, y, v[2])
                .with_context(|| format!("{} line {line}", path.display()))?;
            n_points += 1;
        }
    }
    for path in &opt.contours {
        let text = read_text(path)?;
        let recs = records(&text, 4).with_context(|| path.display().to_string())?;
        let mut i = 0;
        while i < recs.len() {
            let id = recs[i].1[0];
            let mut line = Vec::new();
            while i < recs.len() && recs[i].1[0] == id {
                let v = &recs[i].1;
                let (x, y) = target.cell(v[1], v[2]);
                line.push((x, y, v[3]));
                i += 1;
            }
            known
                .add_polyline(&line)
                .with_context(|| format!("{}: line {id}", path.display()))?;
            n_lines += 1;
        }
    }
    let cells = known.cells().len();
    let surface = known
        .approximate(opt.r)
        .context("no known elevation inside the grid (check the coordinates and the grid)")?;
    let grid = odetlap::represent(&surface, sample_type);
    let raster = Raster {
        grid,
        meta: target.meta,
    };
    let mut bytes = Vec::new();
    odetlap_raster::write(&raster, format, &mut bytes)
        .with_context(|| format!("writing {}", output.display()))?;
    files::write_atomic(&output, &bytes, opt.force)?;
    println!(
        "known      {n_points} points, {n_lines} lines -> {cells} cells ({} outside the grid)",
        known.outside()
    );
    println!(
        "grid       {}x{} {}, R = {}",
        target.rows,
        target.cols,
        sample_type.name(),
        opt.r
    );
    println!("wrote {}", output.display());
    if let Some(png) = &opt.png {
        let dots = dots(&known, target.cols);
        let title = format!("R = {}", opt.r);
        files::write_atomic(
            png,
            &render::elevation_png(&surface, &title, None, &dots)?,
            opt.force,
        )?;
        println!("wrote {}", png.display());
    }
    Ok(())
}

fn read_text(path: &Path) -> Result<String> {
    String::from_utf8(files::read_bytes(path)?)
        .with_context(|| format!("{}: not UTF-8 text", path.display()))
}

fn dots(known: &KnownCells, cols: usize) -> Vec<(usize, usize)> {
    known
        .cells()
        .iter()
        .map(|&(i, _)| (i / cols, i % cols))
        .collect()
}

/// Figure 2 of the paper, in `dir`.
fn figure2(dir: &Path, force: bool) -> Result<()> {
    const N: usize = 100;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let contours = nested_squares(N);
    let mut csv = String::from("# Figure 2 of the paper: four nested square contours on a 100x100 grid,\n# in cell coordinates (x = column, y = row of a cell centre).\nid,x,y,z\n");
    let mut known = KnownCells::new(N, N)?;
    for (id, line) in contours.iter().enumerate() {
        for &(x, y, z) in line {
            csv += &format!("{},{x},{y},{z}\n", id + 1);
        }
        known.add_polyline(line)?;
    }
    let rs = [0.01, 1.0, 10.0];
    let mut outputs = vec![dir.join("square-contours.csv")];
    for r in rs {
        outputs.push(dir.join(format!("figure2-r{r}.tif")));
        outputs.push(dir.join(format!("figure2-r{r}.png")));
    }
    for p in &outputs {
        files::refuse_existing(p, force)?;
    }
    files::write_atomic(&outputs[0], csv.as_bytes(), force)?;
    let dots = dots(&known, N);
    println!("R      maxima inside  peak   peak cell       contour RMS  contour max");
    for (k, r) in rs.into_iter().enumerate() {
        let g = known.approximate(r)?;
        let (rms, max) = contour_misfit(&known, &g);
        let maxima = local_maxima(&g);
        let (pr, pc) = maxima
            .iter()
            .copied()
            .max_by(|a, b| g.get(a.0, a.1).total_cmp(&g.get(b.0, b.1)))
            .unwrap_or((0, 0));
        let (a, b) = (contours[3][0].0, contours[3][2].0);
        let inside = |v: usize| (v as f64) > a && (v as f64) < b;
        let inner = maxima
            .iter()
            .filter(|&&(r, c)| inside(r) && inside(c))
            .count();
        let where_ = if inside(pr) && inside(pc) {
            "in "
        } else {
            "out"
        };
        println!(
            "{r:<6} {:>5} {inner:>6}  {:.3}  ({pr:>2}, {pc:>2}) {where_}   {rms:.4}       {max:.4}",
            maxima.len(),
            g.get(pr, pc),
        );
        let raster = Raster {
            grid: g.clone(),
            meta: RasterMeta::new(SampleType::F64),
        };
        let mut bytes = Vec::new();
        odetlap_raster::write(&raster, odetlap_raster::Format::GeoTiff, &mut bytes)?;
        files::write_atomic(&outputs[1 + 2 * k], &bytes, force)?;
        let title = format!(
            "Figure 2, R = {r}: peak {:.2} at ({pr}, {pc})",
            g.get(pr, pc)
        );
        files::write_atomic(
            &outputs[2 + 2 * k],
            &render::elevation_png(&g, &title, Some(0.25), &dots)?,
            force,
        )?;
    }
    let (a, b) = (contours[3][0].0 as usize, contours[3][2].0 as usize);
    println!(
        "contours at heights 1 to 4 from the outside in; the innermost runs along rows and columns {a} and {b}"
    );
    for p in &outputs {
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// RMS and largest difference between the surface and the known values at known cells.
fn contour_misfit(known: &KnownCells, g: &Grid) -> (f64, f64) {
    let cells = known.cells();
    let (mut sq, mut max) = (0.0, 0.0f64);
    for &(i, z) in &cells {
        let d = (g.values()[i] - z).abs();
        sq += d * d;
        max = max.max(d);
    }
    ((sq / cells.len().max(1) as f64).sqrt(), max)
}
