//! `--method lattice` through the binary: on every DEM of the shared corpus the odetlap
//! readers take (skipped without `ODETLAP_DATA`), every valid cell of the decoded file,
//! read back from disk, is within the bound, voids stay voids, georeferencing comes back;
//! flags the method cannot honour are refused in one line.

use crate::max_error::bounds_hold;
use crate::util::*;

#[test]
fn lattice_bounds_hold_on_the_real_dems() {
    let Some(data) = data_dir("lattice_bounds_hold_on_the_real_dems") else {
        return;
    };
    for (file, bounds) in [
        ("tiles400/hill2.tif", &[2.0, 10.0][..]),
        ("native/N44W072.hgt", &[5.0, 20.0]),
        ("voids/N22W160.tif", &[5.0, 20.0]),
        ("float/lidar_dem_1m.tif", &[0.1, 0.5]),
        ("float/topobathy_pnw.tif", &[5.0, 50.0]),
        ("native/srtmgl3_boulder_co.asc", &[10.0]),
        ("large/gebco2023_kyrgyz_west.tif", &[50.0]),
    ] {
        bounds_hold(&data.join(file), bounds, &["--method", "lattice"]);
    }
}

#[test]
fn lattice_flags_it_cannot_honour_are_refused() {
    let dir = Dir::new();
    let grid = odetlap::represent(
        &odetlap::synthetic::fractal_terrain(40, 50, 300.0, 2),
        odetlap::SampleType::I16,
    );
    let raster = odetlap_raster::Raster {
        grid,
        meta: odetlap::RasterMeta::new(odetlap::SampleType::I16),
    };
    let input = dir.write_raster("t.tif", &raster);
    let out = dir.path("t.odtl");
    for (extra, needle) in [
        (&["--lattice", "4"][..], "odd"),
        (&["--lattice", "4.5"], "odd"),
        (&["--tiles", "64"], "one piece"),
        (&["--points", "300"], "not on points"),
        (&["--value-step", "0"], "value step"),
    ] {
        let mut a = args!["compress", &input, "-o", &out, "--method", "lattice"];
        a.extend(extra.iter().map(std::ffi::OsString::from));
        fails(a, &[needle]);
    }
}
