//! `odetlap experiment` on a small synthetic DEM: each experiment runs and writes the rows
//! it should.

use crate::util::*;
use odetlap::{RasterMeta, SampleType};
use odetlap_raster::Raster;

fn csv_rows(path: &std::path::Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

/// The file is a PNG chart with lines in more than one colour.
#[track_caller]
fn assert_png(path: &std::path::Path) {
    let img = image::open(path).expect("a PNG").to_rgb8();
    assert!(img.width() >= 500 && img.height() >= 400);
    let coloured = img
        .pixels()
        .filter(|p| {
            let [r, g, b] = p.0;
            r.max(g).max(b) - r.min(g).min(b) > 60
        })
        .count();
    assert!(coloured > 200, "{coloured} coloured pixels: no lines drawn");
}

#[test]
fn each_experiment_writes_its_table() {
    let dir = Dir::new();
    let grid = odetlap::synthetic::fractal_terrain(100, 100, 500.0, 2);
    let dem = dir.write_raster(
        "t.tif",
        &Raster {
            grid,
            meta: RasterMeta::new(SampleType::I16),
        },
    );
    let csv = dir.path("table1.csv");
    let png = dir.path("table1.png");
    ok(args![
        "experiment",
        "table1",
        dem,
        "--csv",
        csv,
        "--png",
        png,
        "-q"
    ]);
    assert_png(&png);
    // An existing result is kept unless --force.
    fails(
        args!["experiment", "table1", dem, "--csv", csv, "-q"],
        &["already exists"],
    );
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 2, "zone on and off");
    assert_eq!((rows[0][1].as_str(), rows[1][1].as_str()), ("5", "0"));
    assert!(rows.iter().all(|r| r[2] == "1000"), "300 + 14 x 50 points");

    ok(args![
        "experiment",
        "table3",
        dem,
        "--counts",
        "16,64",
        "--csv",
        csv,
        "--png",
        png,
        "--force",
        "-q"
    ]);
    assert_png(&png);
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 6 * 2, "six strategies, two counts");
    assert!(rows.iter().any(|r| r[1] == "tin" && r[2] == "64"));

    ok(args![
        "experiment",
        "fig7",
        dem,
        "--csv",
        csv,
        "--png",
        png,
        "-f",
        "-q"
    ]);
    assert_png(&png);
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].len(), 8, "raw baseline and five schemes");

    ok(args![
        "experiment",
        "fig9",
        dem,
        "--fig9-points",
        "40",
        "--csv",
        csv,
        "--png",
        png,
        "-f",
        "-q"
    ]);
    assert_png(&png);
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 31, "10 TIN points, then one per solve up to 40");
    assert_eq!(rows.last().unwrap()[1], "40");

    ok(args![
        "experiment",
        "table2",
        dem,
        "--csv",
        csv,
        "--png",
        png,
        "-f",
        "-q"
    ]);
    assert_png(&png);
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 1);
    assert!(rows[0][5].parse::<usize>().unwrap() > 0 && rows[0][6].parse::<usize>().unwrap() > 0);
    // The total is the size of the file `compress --init tin` writes.
    let odtl = dir.path("t.odtl");
    let out = ok(args!["compress", dem, "-o", odtl, "--init", "tin", "-q"]);
    assert_eq!(rows[0][7], field(&out, "bytes", "bytes"));
    assert_eq!(
        rows[0][2],
        format!("{:.3}", field(&out, "error", "RMS").parse::<f64>().unwrap())
    );
}
