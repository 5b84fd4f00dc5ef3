//! Pictures as PNG bytes: raster maps (hillshade, signed error, stored points) and line
//! charts of the experiments. Text uses an embedded subset of DejaVu Sans
//! (`assets/`), so nothing depends on fonts installed on the machine.

use anyhow::{anyhow, Result};
use odetlap::Grid;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::sync::Once;

/// DejaVu Sans, cut down to ASCII and a few symbols (see `assets/README.md`).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans-subset.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in and known to parse; a failure would only lose text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

fn font(size: u32) -> TextStyle<'static> {
    register_font();
    ("sans-serif", size).into_font().color(&BLACK)
}

fn plot_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e}")
}

/// Encodes an RGB buffer as PNG.
pub fn encode_png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder
        .write_header()
        .map_err(|e| anyhow!("encoding PNG: {e}"))?;
    writer
        .write_image_data(rgb)
        .map_err(|e| anyhow!("encoding PNG: {e}"))?;
    writer.finish().map_err(|e| anyhow!("encoding PNG: {e}"))?;
    Ok(out)
}

/// How grid cells map to pixels: `f` pixels per cell (below 1 for large grids).
#[derive(Clone, Copy, Debug)]
pub struct MapScale {
    rows: usize,
    cols: usize,
    f: f64,
}

impl MapScale {
    /// Large grids are shrunk to at most 1024 pixels a side, small ones blown up by a
    /// whole factor to at least 400.
    pub fn for_grid(rows: usize, cols: usize) -> MapScale {
        let big = rows.max(cols).max(1) as f64;
        let f = if big > 1024.0 {
            1024.0 / big
        } else if big < 400.0 {
            (400.0 / big).floor()
        } else {
            1.0
        };
        MapScale { rows, cols, f }
    }
    /// Picture width and height.
    pub fn size(&self) -> (u32, u32) {
        (
            ((self.cols as f64 * self.f).round() as u32).max(1),
            ((self.rows as f64 * self.f).round() as u32).max(1),
        )
    }
    fn cell(&self, x: u32, y: u32) -> (usize, usize) {
        let r = ((y as f64 + 0.5) / self.f) as usize;
        let c = ((x as f64 + 0.5) / self.f) as usize;
        (r.min(self.rows - 1), c.min(self.cols - 1))
    }
    fn pixel(&self, r: usize, c: usize) -> (i32, i32) {
        (
            ((c as f64 + 0.5) * self.f) as i32,
            ((r as f64 + 0.5) * self.f) as i32,
        )
    }
}

/// Colour of a void cell on every map.
const VOID: [u8; 3] = [190, 215, 245];

/// An RGB picture of a grid, one colour per cell from `colour` (voids light blue).
fn paint(grid: &Grid, scale: MapScale, colour: impl Fn(f64) -> [u8; 3]) -> Vec<u8> {
    let (w, h) = scale.size();
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        for x in 0..w {
            let (r, c) = scale.cell(x, y);
            let v = grid.get(r, c);
            rgb.extend_from_slice(&if v.is_nan() { VOID } else { colour(v) });
        }
    }
    rgb
}

/// Grey level of a hillshade value in `[0, 1]`.
fn grey(v: f64) -> [u8; 3] {
    let g = (40.0 + 215.0 * v.clamp(0.0, 1.0)).round() as u8;
    [g, g, g]
}

/// Blue (negative) through white to red (positive), `t` in `[-1, 1]`.
fn diverging(t: f64) -> [u8; 3] {
    let lerp = |a: [f64; 3], b: [f64; 3], s: f64| {
        [0, 1, 2].map(|i| (a[i] + (b[i] - a[i]) * s).round() as u8)
    };
    let (blue, white, red) = (
        [33.0, 102.0, 172.0],
        [247.0, 247.0, 247.0],
        [178.0, 24.0, 43.0],
    );
    let t = t.clamp(-1.0, 1.0);
    if t < 0.0 {
        lerp(white, blue, -t)
    } else {
        lerp(white, red, t)
    }
}

/// A map picture with a title band above and, optionally, a colour bar on the right.
struct Canvas {
    map: Vec<u8>,
    scale: MapScale,
    title: String,
    bar: Option<ColourBar>,
    dots: Vec<(usize, usize)>,
}

struct ColourBar {
    lo: f64,
    hi: f64,
    label: String,
    colour: fn(f64, f64, f64) -> [u8; 3],
}

const TITLE_H: u32 = 46;
const BAR_W: u32 = 110;
const PAD: u32 = 8;

impl Canvas {
    fn png(&self) -> Result<Vec<u8>> {
        let (mw, mh) = self.scale.size();
        let width = (mw + 2 * PAD + if self.bar.is_some() { BAR_W } else { 0 }).max(420);
        let height = mh + TITLE_H + PAD;
        let mut buf = vec![255u8; (width * height * 3) as usize];
        for y in 0..mh {
            let src = (y * mw * 3) as usize..((y + 1) * mw * 3) as usize;
            let at = (((y + TITLE_H) * width + PAD) * 3) as usize;
            buf[at..at + src.len()].copy_from_slice(&self.map[src]);
        }
        {
            let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
            root.draw(&Text::new(self.title.clone(), (PAD as i32, 6), font(17)))
                .map_err(plot_err)?;
            // Dense point sets (contours) get small dots, so the map shows between them.
            let (w, h) = (self.scale.cols as f64, self.scale.rows as f64);
            let dense = self.dots.len() as f64 > 0.02 * w * h;
            let dot = if dense {
                (self.scale.f * 0.3).clamp(1.0, 2.0) as i32
            } else {
                (self.scale.f * 0.8).clamp(1.5, 4.0) as i32
            };
            for &(r, c) in &self.dots {
                let (x, y) = self.scale.pixel(r, c);
                let centre = (x + PAD as i32, y + TITLE_H as i32);
                root.draw(&Circle::new(centre, dot, RGBColor(220, 30, 30).filled()))
                    .map_err(plot_err)?;
            }
            if let Some(bar) = &self.bar {
                let x0 = (mw + 2 * PAD + 10) as i32;
                let (y0, y1) = (TITLE_H as i32 + 6, (TITLE_H + mh) as i32 - 6);
                let span = (y1 - y0).max(1);
                for y in y0..y1 {
                    let v = bar.hi - (bar.hi - bar.lo) * (y - y0) as f64 / span as f64;
                    let [r, g, b] = (bar.colour)(v, bar.lo, bar.hi);
                    root.draw(&Rectangle::new(
                        [(x0, y), (x0 + 18, y + 1)],
                        RGBColor(r, g, b).filled(),
                    ))
                    .map_err(plot_err)?;
                }
                root.draw(&Rectangle::new(
                    [(x0, y0), (x0 + 18, y1)],
                    BLACK.stroke_width(1),
                ))
                .map_err(plot_err)?;
                for i in 0..=4 {
                    let v = bar.hi - (bar.hi - bar.lo) * i as f64 / 4.0;
                    let y = y0 + span * i / 4;
                    root.draw(&PathElement::new(vec![(x0 + 18, y), (x0 + 23, y)], BLACK))
                        .map_err(plot_err)?;
                    root.draw(&Text::new(format_tick(v), (x0 + 26, y - 6), font(12)))
                        .map_err(plot_err)?;
                }
                root.draw(&Text::new(bar.label.clone(), (x0 - 4, 28), font(12)))
                    .map_err(plot_err)?;
            }
            root.present().map_err(plot_err)?;
        }
        encode_png(&buf, width, height)
    }
}

fn format_tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

/// A hillshade (values in `[0, 1]`), optionally with dots at `points`.
pub fn hillshade_png(shade: &Grid, title: &str, points: &[(usize, usize)]) -> Result<Vec<u8>> {
    let scale = MapScale::for_grid(shade.rows(), shade.cols());
    Canvas {
        map: paint(shade, scale, grey),
        scale,
        title: title.into(),
        bar: None,
        dots: points.to_vec(),
    }
    .png()
}

/// The signed error `recon - original`, blue below and red above, with a colour bar
/// symmetric about zero reaching the largest error.
pub fn error_png(original: &Grid, recon: &Grid, title: &str, unit: &str) -> Result<Vec<u8>> {
    let diff: Vec<f64> = original
        .values()
        .iter()
        .zip(recon.values())
        .map(|(&o, &r)| r - o)
        .collect();
    let diff = Grid::new(original.rows(), original.cols(), diff)?;
    let lim = diff
        .values()
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    let scale = MapScale::for_grid(diff.rows(), diff.cols());
    Canvas {
        map: paint(&diff, scale, |v| diverging(v / lim)),
        scale,
        title: title.into(),
        bar: Some(ColourBar {
            lo: -lim,
            hi: lim,
            label: format!("error ({unit})"),
            colour: |v, _, hi| diverging(v / hi),
        }),
        dots: Vec::new(),
    }
    .png()
}

/// Viridis-like ramp, `t` in `[0, 1]`.
fn ramp(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (t.floor() as usize).min(STOPS.len() - 2);
    let s = t - i as f64;
    [0, 1, 2].map(|k| (STOPS[i][k] + (STOPS[i + 1][k] - STOPS[i][k]) * s).round() as u8)
}

/// A contour plot: elevation in colour with a colour bar, dark isolines every `step`
/// (about a dozen over the range when `None`), and dots at `points`.
pub fn elevation_png(
    grid: &Grid,
    title: &str,
    step: Option<f64>,
    points: &[(usize, usize)],
) -> Result<Vec<u8>> {
    let (lo, hi) = grid.range().unwrap_or((0.0, 1.0));
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    let step = step.unwrap_or_else(|| nice_step(span / 12.0));
    let scale = MapScale::for_grid(grid.rows(), grid.cols());
    let mut map = paint(grid, scale, |v| ramp((v - lo) / span));
    // Isolines: a pixel whose cell is in another band than the cell right or below it.
    let (w, h) = scale.size();
    let band = |x: u32, y: u32| {
        let (r, c) = scale.cell(x, y);
        (grid.get(r, c) / step).floor()
    };
    for y in 0..h {
        for x in 0..w {
            let b = band(x, y);
            let edge = (x + 1 < w && band(x + 1, y) != b) || (y + 1 < h && band(x, y + 1) != b);
            if edge && !b.is_nan() {
                let at = ((y * w + x) * 3) as usize;
                map[at..at + 3].copy_from_slice(&[25, 25, 25]);
            }
        }
    }
    Canvas {
        map,
        scale,
        title: format!("{title} (lines every {})", format_tick(step)),
        bar: Some(ColourBar {
            lo,
            hi,
            label: "elevation".into(),
            colour: |v, lo, hi| ramp((v - lo) / (hi - lo).max(f64::MIN_POSITIVE)),
        }),
        dots: points.to_vec(),
    }
    .png()
}

/// 1, 2 or 5 times a power of ten, near `x`.
fn nice_step(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    p * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}

#[cfg(feature = "research")]
/// One line of a chart.
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points, in x order.
    pub points: Vec<(f64, f64)>,
}

#[cfg(feature = "research")]
/// One chart panel.
pub struct Panel {
    /// Caption above the panel.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// When set, x values are 0, 1, ... and these are their names.
    pub categories: Option<Vec<String>>,
}

#[cfg(feature = "research")]
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

#[cfg(feature = "research")]
/// Panels side by side (up to three a row) under one title.
pub fn chart_png(title: &str, panels: &[Panel]) -> Result<Vec<u8>> {
    let per_row = panels.len().clamp(1, 3);
    let n_rows = panels.len().div_ceil(per_row).max(1);
    let (pw, ph) = (520u32, 400u32);
    let (width, height) = (pw * per_row as u32, ph * n_rows as u32 + 36);
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, body) = root.split_vertically(36);
        top.draw(&Text::new(title.to_string(), (10, 8), font(20)))
            .map_err(plot_err)?;
        let areas = body.split_evenly((n_rows, per_row));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            draw_panel(panel, area)?;
        }
        root.present().map_err(plot_err)?;
    }
    encode_png(&buf, width, height)
}

#[cfg(feature = "research")]
fn draw_panel<DB: DrawingBackend>(
    panel: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pts = panel.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if let Some(cats) = &panel.categories {
        (x0, x1) = (-0.5, cats.len() as f64 - 0.5);
    } else if x1 == x0 {
        x1 = x0 + 1.0;
    }
    // Errors and bytes start from zero, so bars of different panels compare by eye.
    let y0 = y0.min(0.0);
    let y1 = if y1 > y0 { y1 * 1.08 } else { y0 + 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title.clone(), font(15))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(plot_err)?;
    let cats = panel.categories.clone();
    let n_cats = cats.as_ref().map_or(0, Vec::len);
    let x_fmt = move |x: &f64| match &cats {
        Some(c) => {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < c.len() {
                c[i as usize].clone()
            } else {
                String::new()
            }
        }
        None => format_tick(*x),
    };
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(panel.x_label.clone())
        .y_desc(panel.y_label.clone())
        .label_style(font(12))
        .axis_desc_style(font(13))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&|y: &f64| format_tick(*y))
        .light_line_style(RGBColor(235, 235, 235));
    if n_cats > 0 {
        mesh.x_labels(n_cats * 2 + 1);
    }
    mesh.draw().map_err(plot_err)?;
    for (i, s) in panel.series.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.1.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
            .map_err(plot_err)?
            .label(s.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
        if pts.len() <= 60 {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                .map_err(plot_err)?;
        }
    }
    chart
        .configure_series_labels()
        .label_font(font(11))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .position(if n_cats > 0 {
            SeriesLabelPosition::LowerRight
        } else {
            SeriesLabelPosition::UpperRight
        })
        .draw()
        .map_err(plot_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A decoded 8-bit RGB picture.
    struct Rgb {
        width: u32,
        height: u32,
        data: Vec<u8>,
    }

    impl Rgb {
        fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            [self.data[i], self.data[i + 1], self.data[i + 2]]
        }

        #[cfg(feature = "research")]
        fn pixels(&self) -> impl Iterator<Item = [u8; 3]> + '_ {
            self.data.chunks_exact(3).map(|p| [p[0], p[1], p[2]])
        }
    }

    fn decode(bytes: &[u8]) -> Rgb {
        let reader = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = reader.read_info().unwrap();
        let mut data = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut data).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        data.truncate(info.buffer_size());
        Rgb {
            width: info.width,
            height: info.height,
            data,
        }
    }

    #[test]
    fn hillshade_picture_has_the_map_and_red_dots_where_the_points_are() {
        let shade = Grid::from_fn(400, 400, |_, _| 0.5);
        let png = hillshade_png(&shade, "test", &[(200, 100)]).unwrap();
        let img = decode(&png);
        assert!(img.width >= 400 + 2 * PAD && img.height == 400 + TITLE_H + PAD);
        // Mid grey away from the point, red at it.
        let g = img.pixel(PAD + 300, TITLE_H + 300);
        assert_eq!(g, grey(0.5));
        let p = img.pixel(PAD + 100, TITLE_H + 200);
        assert!(p[0] > 200 && p[1] < 60, "{p:?}");
        // The title drew dark pixels in the band above the map.
        let dark = (0..img.width)
            .flat_map(|x| (0..TITLE_H).map(move |y| (x, y)))
            .filter(|&(x, y)| img.pixel(x, y)[0] < 100)
            .count();
        assert!(dark > 20, "no title text drawn");
    }

    #[test]
    fn error_picture_is_red_above_and_blue_below() {
        let a = Grid::from_fn(10, 10, |_, _| 0.0);
        let b = Grid::from_fn(10, 10, |_, c| if c < 5 { -2.0 } else { 2.0 });
        let img = decode(&error_png(&a, &b, "err", "m").unwrap());
        let f = MapScale::for_grid(10, 10).f as u32;
        assert_eq!(f, 40);
        let left = img.pixel(PAD + f, TITLE_H + f);
        let right = img.pixel(PAD + 8 * f, TITLE_H + f);
        assert_eq!(left, diverging(-1.0));
        assert_eq!(right, diverging(1.0));
    }

    #[test]
    fn large_grids_shrink_and_small_ones_grow() {
        assert_eq!(MapScale::for_grid(3601, 3601).size(), (1024, 1024));
        assert_eq!(MapScale::for_grid(91, 120).size(), (360, 273));
        assert_eq!(MapScale::for_grid(400, 400).size(), (400, 400));
    }

    #[cfg(feature = "research")]
    #[test]
    fn a_chart_is_a_png_with_lines_in_the_palette_colours() {
        let panel = Panel {
            title: "p".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series {
                name: "a".into(),
                points: vec![(0.0, 0.0), (10.0, 10.0)],
            }],
            categories: None,
        };
        let img = decode(&chart_png("t", &[panel]).unwrap());
        let blue = img
            .pixels()
            .filter(|p| *p == [PALETTE[0].0, PALETTE[0].1, PALETTE[0].2])
            .count();
        assert!(blue > 100, "{blue} line pixels");
    }
}
