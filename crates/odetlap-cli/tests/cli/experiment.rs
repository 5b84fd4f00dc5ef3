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
    let (width, height, pixels) = read_png(path);
    assert!(width >= 500 && height >= 400);
    let coloured = pixels
        .iter()
        .filter(|&&[r, g, b]| r.max(g).max(b) - r.min(g).min(b) > 60)
        .count();
    assert!(coloured > 200, "{coloured} coloured pixels: no lines drawn");
}

#[cfg(feature = "research")]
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
    let out = ok(args!["compress", dem, "-o", odtl, "--init", "tin"]);
    assert_eq!(rows[0][7], field(&out, "bytes", "bytes"));
    assert_eq!(
        rows[0][2],
        format!("{:.3}", field(&out, "error", "RMS").parse::<f64>().unwrap())
    );
}

#[cfg(feature = "research")]
#[test]
fn bench_rd_sweeps_budgets_beside_the_peers() {
    let dir = Dir::new();
    let grid = odetlap::synthetic::fractal_terrain(80, 90, 500.0, 4);
    let dem = dir.write_raster(
        "t.tif",
        &Raster {
            grid,
            meta: RasterMeta::new(SampleType::I16),
        },
    );
    let peers = dir.path("peers.csv");
    std::fs::write(
        &peers,
        "dem,rows,cols,mode,target,codec,knob,setting,bytes,ratio,bpp,rms,mae,max_abs,enc_ms,dec_ms,status,note\n\
         t.tif,80,90,bytes,900,jpeg2k,psnr_db,70,890,16,0.9,9.5,7.0,40.0,1,1,ok,\"quoted, with a comma\"\n\
         t.tif,80,90,bytes,1800,jpeg2k,psnr_db,75,1790,8,1.9,5.5,4.0,25.0,1,1,ok,\"x\"\n\
         t.tif,80,90,bytes,1800,sz3,abs_eb,9,1700,8,1.9,6.5,4.5,20.0,1,1,ok,\"y\"\n",
    )
    .unwrap();
    let (csv, png) = (dir.path("rd.csv"), dir.path("rd.png"));
    let out = ok(args![
        "bench", "rd", dem, "--bytes", "900,1800", "--peers", peers, "--csv", csv, "--png", png
    ]);
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 2);
    for (row, budget) in rows.iter().zip([900usize, 1800]) {
        assert_eq!(row[0], "t");
        assert_eq!(row[1], budget.to_string());
        let bytes: usize = row[2].parse().unwrap();
        assert!(bytes <= budget, "{bytes} over {budget}");
    }
    // The best peer of each target is named with our error's ratio to it.
    assert!(out.contains("9.50 jpeg2k (x"), "{out}");
    assert!(out.contains("20.00 sz3 (x"), "{out}");
    assert_png(&png);
    // The chart comes back from the CSV without compressing.
    let again = dir.path("again.png");
    ok(args![
        "bench",
        "rd",
        "--from-csv",
        csv,
        "--peers",
        peers,
        "--png",
        again
    ]);
    assert_png(&again);
}
