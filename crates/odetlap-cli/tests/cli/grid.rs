//! `odetlap grid`: rasters from XYZ points and contour lines, on grids given by size,
//! extent or template, and the paper's Figure 2.

use crate::util::*;
use odetlap::meta::tags;
use odetlap::{GeoTag, Grid, RasterMeta, SampleType, TagValue};
use odetlap_raster::{GeoTransform, Raster};

#[test]
fn points_on_a_bare_grid_are_matched_closely_with_a_small_r() {
    let dir = Dir::new();
    let csv = dir.path("pts.csv");
    // x = column, y = row; a header line and a comment.
    std::fs::write(
        &csv,
        "x,y,z\n# corners and centre\n0,0,10\n19,0,20\n0 14 30\n19;14;40\n10,7,100\n",
    )
    .unwrap();
    let out = dir.path("s.tif");
    let text = ok(args!["grid", "--points", csv, "--size", "15x20", "-o", out]);
    assert!(
        text.contains("5 points, 0 lines -> 5 cells (0 outside"),
        "{text}"
    );
    let r = read_raster(&out);
    assert_eq!((r.grid.rows(), r.grid.cols()), (15, 20));
    assert_eq!(r.meta.sample_type, SampleType::F32);
    assert!(r.meta.georef.is_empty());
    for (row, col, z) in [
        (0, 0, 10.0),
        (0, 19, 20.0),
        (14, 0, 30.0),
        (14, 19, 40.0),
        (7, 10, 100.0),
    ] {
        assert!(
            (r.grid.get(row, col) - z).abs() < 0.05,
            "({row},{col}): {}",
            r.grid.get(row, col)
        );
    }
    // The centre is a peak.
    assert_eq!(
        odetlap::surface::local_maxima(&r.grid).first(),
        Some(&(7, 10))
    );
    // A larger R trades closeness for smoothness.
    let smooth = dir.path("smooth.tif");
    ok(args![
        "grid", "--points", csv, "--size", "15x20", "-o", smooth, "--r", "10"
    ]);
    let s = read_raster(&smooth);
    assert!(s.grid.get(7, 10) < r.grid.get(7, 10) - 1.0);
}

#[test]
fn contours_in_map_coordinates_on_an_extent_and_on_a_template() {
    let dir = Dir::new();
    // A 30 m grid, 40 x 50 cells, lower-left corner (500000, 4000000).
    let (x0, y0, s) = (500_000.0, 4_000_000.0, 30.0);
    // A closed rectangle through the centres of columns c0, c1 and rows r0, r1 (row 0 is
    // the north edge, at y0 + 40 s).
    let line = |id: u32, z: f64, (c0, c1): (f64, f64), (r0, r1): (f64, f64)| {
        let (xa, xb) = (x0 + (c0 + 0.5) * s, x0 + (c1 + 0.5) * s);
        let (ya, yb) = (y0 + (39.5 - r0) * s, y0 + (39.5 - r1) * s);
        format!("{id},{xa},{ya},{z}\n{id},{xb},{ya},{z}\n{id},{xb},{yb},{z}\n{id},{xa},{yb},{z}\n{id},{xa},{ya},{z}\n")
    };
    let csv = dir.path("c.csv");
    std::fs::write(
        &csv,
        format!(
            "id,x,y,z\n{}{}",
            line(1, 100.0, (5.0, 45.0), (3.0, 36.0)),
            line(2, 200.0, (15.0, 35.0), (9.0, 30.0))
        ),
    )
    .unwrap();
    let out = dir.path("e.tif");
    let extent = format!("{x0},{y0},{},{}", x0 + 50.0 * s, y0 + 40.0 * s);
    let png = dir.path("e.png");
    let text = ok(args![
        "grid",
        "--contours",
        csv,
        "--extent",
        extent,
        "--cell-size",
        "30",
        "-o",
        out,
        "--png",
        png
    ]);
    assert!(text.contains("0 points, 2 lines"), "{text}");
    let (width, height, _) = read_png(&png);
    assert!(width > 0 && height > 0);
    let r = read_raster(&out);
    assert_eq!((r.grid.rows(), r.grid.cols()), (40, 50));
    let gt = GeoTransform::from_meta(&r.meta).unwrap();
    assert_eq!((gt.x0, gt.y0, gt.dx, gt.dy), (x0, y0 + 40.0 * s, s, -s));
    // The north edge of the inner contour runs along row 9, from column 15 to 35.
    let (c, row) = gt.to_cell(x0 + 25.5 * s, y0 + 30.5 * s);
    assert!(
        (c - 25.0).abs() < 1e-9 && (row - 9.0).abs() < 1e-9,
        "{c},{row}"
    );
    assert!(
        (r.grid.get(9, 25) - 200.0).abs() < 0.5,
        "{}",
        r.grid.get(9, 25)
    );
    assert!((r.grid.get(20, 5) - 100.0).abs() < 0.5);
    // Inside the inner contour the surface rises above it.
    assert!(r.grid.get(20, 25) > 200.0);

    // The same on a template: the output takes its size, georeferencing and CRS.
    let mut georef = GeoTransform {
        x0,
        dx: s,
        rx: 0.0,
        y0: y0 + 40.0 * s,
        ry: 0.0,
        dy: -s,
    }
    .to_plain_tags();
    georef.push(GeoTag {
        code: tags::GEO_KEY_DIRECTORY,
        value: TagValue::Shorts(vec![
            1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32611,
        ]),
    });
    let template = dir.write_raster(
        "tpl.tif",
        &Raster {
            grid: Grid::from_fn(40, 50, |_, _| 0.0),
            meta: RasterMeta {
                georef: georef.clone(),
                ..RasterMeta::new(SampleType::I16)
            },
        },
    );
    let out2 = dir.path("t.asc");
    ok(args![
        "grid",
        "--contours",
        csv,
        "--template",
        template,
        "-o",
        out2,
        "--type",
        "int16"
    ]);
    let t = read_raster(&out2);
    assert_eq!(
        t.meta.sample_type.name(),
        "int32",
        ".asc integers read back as int32"
    );
    assert_eq!(t.grid.get(9, 25), 200.0);
    let out3 = dir.path("t.tif");
    ok(args![
        "grid",
        "--contours",
        csv,
        "--template",
        template,
        "-o",
        out3
    ]);
    let t = read_raster(&out3);
    assert_eq!(t.meta.georef, georef, "CRS and transform of the template");
    for (a, b) in t.grid.values().iter().zip(r.grid.values()) {
        assert!((a - b).abs() < 1e-3);
    }
}

#[test]
fn grid_input_errors_are_one_clear_line() {
    let dir = Dir::new();
    let csv = dir.path("p.csv");
    std::fs::write(&csv, "1,2,3\n4,5\n").unwrap();
    let out = dir.path("o.tif");
    fails(
        args!["grid", "--points", csv, "--size", "10x10", "-o", out],
        &["line 2", "3 numbers"],
    );
    std::fs::write(&csv, "1,2,3\n").unwrap();
    fails(
        args!["grid", "--points", csv, "--size", "10by10", "-o", out],
        &["--size", "ROWSxCOLS"],
    );
    fails(
        args!["grid", "--points", csv, "-o", out],
        &["--template", "--extent", "--size"],
    );
    fails(
        args!["grid", "--size", "10x10", "-o", out],
        &["--points", "--contours"],
    );
    fails(
        args!["grid", "--points", csv, "--size", "10x10", "-o", out, "--r", "0"],
        &["--r", "positive"],
    );
    std::fs::write(&csv, "100,200,3\n").unwrap();
    fails(
        args!["grid", "--points", csv, "--size", "10x10", "-o", out],
        &["no known elevation inside the grid"],
    );
    assert!(!out.exists(), "no output after a failure");
}

#[test]
fn figure_2_puts_the_peak_inside_the_innermost_contour() {
    let dir = Dir::new();
    let fig = dir.path("fig2");
    let text = ok(args!["grid", "--figure2", fig]);
    // R = 1 and R = 10 rows: one maximum inside the innermost contour, above its height 4.
    for r in ["1 ", "10 "] {
        let row: Vec<&str> = text
            .lines()
            .find(|l| l.starts_with(r))
            .unwrap_or_else(|| panic!("no row for R = {r}: {text}"))
            .split_whitespace()
            .collect();
        assert_eq!(row[2], "1", "one maximum inside: {row:?}");
        assert!(row[3].parse::<f64>().unwrap() > 4.0, "{row:?}");
        assert!(row.contains(&"in"), "{row:?}");
    }
    for f in [
        "square-contours.csv",
        "figure2-r1.tif",
        "figure2-r1.png",
        "figure2-r10.tif",
        "figure2-r10.png",
    ] {
        assert!(fig.join(f).exists(), "{f}");
    }
    // R = 10 is smoother than R = 1: its surface misses the contours by more.
    let g1 = read_raster(&fig.join("figure2-r1.tif")).grid;
    let g10 = read_raster(&fig.join("figure2-r10.tif")).grid;
    let at_contour = |g: &Grid| (g.get(39, 50) - 4.0).abs();
    assert!(at_contour(&g10) > at_contour(&g1));
    // The written contours grid again to the same surface.
    let again = dir.path("again.tif");
    ok(args![
        "grid",
        "--contours",
        fig.join("square-contours.csv"),
        "--size",
        "100x100",
        "--r",
        "1",
        "-o",
        again,
        "--type",
        "float64"
    ]);
    assert_eq!(read_raster(&again).grid, g1);
    fails(args!["grid", "--figure2", fig], &["already exists"]);
}
