//! Write/read round trips of every format on small synthetic rasters, and bad input.

use super::*;
use odetlap::meta::tags;
use odetlap::{GeoTag, SampleType, TagValue};

fn utm_georef() -> Vec<GeoTag> {
    vec![
        GeoTag {
            code: tags::MODEL_PIXEL_SCALE,
            value: TagValue::Doubles(vec![30.0, 30.0, 0.0]),
        },
        GeoTag {
            code: tags::MODEL_TIEPOINT,
            value: TagValue::Doubles(vec![0.0, 0.0, 0.0, 380000.0, 3800000.0, 0.0]),
        },
        GeoTag {
            code: tags::GEO_KEY_DIRECTORY,
            value: TagValue::Shorts(vec![
                1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32611,
            ]),
        },
        GeoTag {
            code: tags::GEO_ASCII_PARAMS,
            value: TagValue::Ascii("WGS 84 / UTM zone 11N|".into()),
        },
    ]
}

fn grid_with_voids(rows: usize, cols: usize, t: SampleType) -> Grid {
    Grid::from_fn(rows, cols, |r, c| {
        if (r * cols + c) % 17 == 3 {
            f64::NAN
        } else {
            let v = 1000.0 + 37.25 * r as f64 - 11.5 * c as f64;
            t.represent(v)
        }
    })
}

fn same(a: &Grid, b: &Grid) -> bool {
    a.rows() == b.rows()
        && a.cols() == b.cols()
        && a.values()
            .iter()
            .zip(b.values())
            .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
}

#[test]
fn geotiff_round_trips_every_type_with_tags_and_nodata() {
    for t in SampleType::ALL {
        let nodata = match t {
            SampleType::U16 => Some(0.0),
            SampleType::F32 | SampleType::F64 => None,
            _ => Some(-9999.0),
        };
        let raster = Raster {
            grid: grid_with_voids(23, 31, t),
            meta: RasterMeta {
                sample_type: t,
                nodata,
                georef: utm_georef(),
            },
        };
        let mut bytes = Vec::new();
        write(&raster, Format::GeoTiff, &mut bytes).unwrap();
        let back = read(&bytes, "x.tif").unwrap();
        assert!(same(&back.grid, &raster.grid), "{t:?}");
        assert_eq!(back.meta, raster.meta, "{t:?}");
    }
}

#[test]
fn geotransform_reads_from_tags() {
    let meta = RasterMeta {
        georef: utm_georef(),
        ..RasterMeta::new(SampleType::I16)
    };
    let gt = GeoTransform::from_meta(&meta).unwrap();
    assert_eq!(
        (gt.x0, gt.dx, gt.y0, gt.dy),
        (380000.0, 30.0, 3800000.0, -30.0)
    );
}

#[test]
fn hgt_round_trips_and_is_georeferenced_from_its_name() {
    let n = 1201;
    let grid = Grid::from_fn(n, n, |r, c| {
        if r == 5 && c == 7 {
            f64::NAN
        } else {
            (r as f64 - c as f64) * 0.5
        }
    });
    let grid = odetlap::represent(&grid, SampleType::I16);
    let raster = Raster {
        grid,
        meta: RasterMeta {
            nodata: Some(-32768.0),
            ..RasterMeta::new(SampleType::I16)
        },
    };
    let mut bytes = Vec::new();
    write(&raster, Format::Hgt, &mut bytes).unwrap();
    assert_eq!(bytes.len(), n * n * 2);
    let back = read(&bytes, "dir/S12E034.hgt").unwrap();
    assert_eq!(
        hgt_tile_name(&back.meta, n, n).as_deref(),
        Some("S12E034.hgt")
    );
    let west = read(&bytes, "N44W072.hgt").unwrap();
    assert_eq!(
        hgt_tile_name(&west.meta, n, n).as_deref(),
        Some("N44W072.hgt")
    );
    assert!(same(&back.grid, &raster.grid));
    let gt = GeoTransform::from_meta(&back.meta).unwrap();
    let cell = 1.0 / 1200.0;
    assert!((gt.x0 - (34.0 - cell / 2.0)).abs() < 1e-12);
    assert!((gt.y0 - (-11.0 + cell / 2.0)).abs() < 1e-12);
    assert!(read(&bytes[..100], "N00E000.hgt").is_err());
    let small = Raster {
        grid: Grid::from_fn(3, 3, |_, _| 0.0),
        meta: RasterMeta::new(SampleType::I16),
    };
    assert!(write(&small, Format::Hgt, &mut Vec::new()).is_err());
}

#[test]
fn ascii_grid_round_trips_ints_and_floats() {
    for t in [SampleType::I32, SampleType::F32] {
        let raster = Raster {
            grid: grid_with_voids(9, 14, t),
            meta: RasterMeta {
                sample_type: t,
                nodata: Some(-9999.0),
                georef: GeoTransform {
                    x0: -105.8,
                    dx: 0.25,
                    rx: 0.0,
                    y0: 40.5,
                    ry: 0.0,
                    dy: -0.25,
                }
                .to_tags(&[], false),
            },
        };
        let mut bytes = Vec::new();
        write(&raster, Format::AsciiGrid, &mut bytes).unwrap();
        let back = read(&bytes, "a.asc").unwrap();
        assert!(same(&back.grid, &raster.grid), "{t:?}");
        assert_eq!(back.meta.sample_type, t);
        assert_eq!(back.meta.nodata, Some(-9999.0));
        let gt = GeoTransform::from_meta(&back.meta).unwrap();
        assert!((gt.x0 + 105.8).abs() < 1e-9 && (gt.y0 - 40.5).abs() < 1e-9 && gt.dx == 0.25);
    }
}

#[test]
fn ascii_grid_centre_registration_and_errors() {
    let ok = "ncols 2\nnrows 2\nxllcenter 10\nyllcenter 20\ncellsize 2\n1 2\n3 4\n";
    let r = read(ok.as_bytes(), "c.asc").unwrap();
    let gt = GeoTransform::from_meta(&r.meta).unwrap();
    assert_eq!((gt.x0, gt.y0), (9.0, 23.0));
    assert_eq!(r.grid.values(), &[1.0, 2.0, 3.0, 4.0]);
    let missing_row = "ncols 2\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 4\n";
    let e = read(missing_row.as_bytes(), "m.asc")
        .unwrap_err()
        .to_string();
    assert!(e.contains("4 values for 3x2"), "{e}");
    let bad = "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 x\n";
    assert!(read(bad.as_bytes(), "b.asc").is_err());
    let no_size = "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\n1 2\n";
    assert!(read(no_size.as_bytes(), "b.asc").is_err());
}

#[test]
fn unknown_and_broken_files_are_errors() {
    assert!(matches!(
        read(b"hello", "x.png"),
        Err(RasterError::UnknownFormat(_))
    ));
    let raster = Raster {
        grid: grid_with_voids(8, 8, SampleType::I16),
        meta: RasterMeta::new(SampleType::I16),
    };
    let mut bytes = Vec::new();
    write(&raster, Format::GeoTiff, &mut bytes).unwrap();
    for cut in [4, 8, 20, bytes.len() / 2] {
        assert!(read(&bytes[..cut], "t.tif").is_err(), "cut at {cut}");
    }
}

#[test]
fn format_from_names_and_magic() {
    assert_eq!(Format::from_file_name("a/B.TIF"), Some(Format::GeoTiff));
    assert_eq!(Format::from_file_name("n44w072.hgt"), Some(Format::Hgt));
    assert_eq!(Format::from_file_name("x.asc"), Some(Format::AsciiGrid));
    assert_eq!(Format::from_file_name("x.bil"), Some(Format::Ehdr));
    assert_eq!(Format::from_file_name("N44W072.DT1"), Some(Format::Dted));
    assert_eq!(Format::from_file_name("q.dem"), Some(Format::UsgsDem));
    assert_eq!(Format::from_file_name("x.img"), None);
    assert!(!Format::Dted.can_write() && Format::GeoTiff.can_write());
    assert_eq!(Format::detect("x.dat", b"UHL10720000W"), Some(Format::Dted));
    assert_eq!(Format::detect("x.dat", b"II*\0...."), Some(Format::GeoTiff));
}

#[test]
fn metres_per_degree_matches_the_wgs84_tables() {
    let (lat, lon) = metres_per_degree(0.0);
    assert!((lat - 110_574.0).abs() < 2.0 && (lon - 111_320.0).abs() < 2.0);
    let (lat, lon) = metres_per_degree(45.0);
    assert!((lat - 111_132.0).abs() < 2.0 && (lon - 78_847.0).abs() < 2.0);
}

#[test]
fn ground_spacing_from_projected_geographic_and_bare_grids() {
    let utm = RasterMeta {
        georef: utm_georef(),
        ..RasterMeta::new(SampleType::I16)
    };
    let (sp, src) = ground_spacing(&utm, 4).unwrap();
    assert_eq!(src, SpacingSource::Projected { unit_metres: 1.0 });
    assert_eq!((sp.dx, sp.dy), (vec![30.0; 4], 30.0));

    // An SRTM tile: geographic keys from the .hgt reader, 3 arc-seconds.
    let n = 1201;
    let mut bytes = Vec::new();
    let hgt = Raster {
        grid: Grid::from_fn(n, n, |_, _| 1.0),
        meta: RasterMeta::new(SampleType::I16),
    };
    write(&hgt, Format::Hgt, &mut bytes).unwrap();
    let back = read(&bytes, "N60E010.hgt").unwrap();
    let (sp, src) = ground_spacing(&back.meta, n).unwrap();
    assert_eq!(src, SpacingSource::Geographic);
    let (lat_m, lon_m) = metres_per_degree(60.5);
    assert!((sp.dy - lat_m / 1200.0).abs() < 0.01, "{}", sp.dy);
    // Row 0 is the north edge (61 N), the last row the south edge (60 N).
    assert!((sp.dx[0] - metres_per_degree(61.0).1 / 1200.0).abs() < 0.01);
    assert!((sp.dx[n - 1] - metres_per_degree(60.0).1 / 1200.0).abs() < 0.01);
    assert!(sp.dx[0] < lon_m / 1200.0 && lon_m / 1200.0 < sp.dx[n - 1]);

    // No CRS: a 1 m grid stays metres, a 3 arc-second one at 40 N reads as degrees.
    let bare = |cell: f64, x0: f64, y0: f64| RasterMeta {
        georef: GeoTransform {
            x0,
            dx: cell,
            rx: 0.0,
            y0,
            ry: 0.0,
            dy: -cell,
        }
        .to_tags(&[], false),
        ..RasterMeta::new(SampleType::F32)
    };
    let (sp, src) = ground_spacing(&bare(1.0, 500_000.0, 4_000_000.0), 3).unwrap();
    assert_eq!(src, SpacingSource::AssumedMetres);
    assert_eq!(sp.dy, 1.0);
    let (sp, src) = ground_spacing(&bare(1.0 / 1200.0, -105.5, 40.2), 3).unwrap();
    assert_eq!(src, SpacingSource::AssumedGeographic);
    assert!((sp.dy - 92.5).abs() < 1.0, "{}", sp.dy);
    assert!(ground_spacing(&RasterMeta::new(SampleType::F32), 3).is_none());
}

/// A little-endian classic TIFF of one strip of int16 samples, built by hand so that
/// each field can lie: `width` x `height` claimed, `strip` bytes stored at `offset`
/// (`None`: right after the header) with `count` claimed, compression `compression`.
fn hand_tiff(
    width: u32,
    height: u32,
    compression: u16,
    strip: &[u8],
    offset: Option<u32>,
    count: u32,
) -> Vec<u8> {
    hand_tiff_with(width, height, compression, strip, offset, count, None)
}

/// [`hand_tiff`] with one more entry `(tag, type, count, value or offset)`.
fn hand_tiff_with(
    width: u32,
    height: u32,
    compression: u16,
    strip: &[u8],
    offset: Option<u32>,
    count: u32,
    extra: Option<(u16, u16, u32, u32)>,
) -> Vec<u8> {
    let mut entries: Vec<(u16, u16, u32, u32)> = vec![
        (256, 4, 1, width),
        (257, 4, 1, height),
        (258, 3, 1, 16),
        (259, 3, 1, compression as u32),
        (262, 3, 1, 1),
        (273, 4, 1, offset.unwrap_or(8)),
        (277, 3, 1, 1),
        (278, 4, 1, height),
        (279, 4, 1, count),
        (339, 3, 1, 2),
    ];
    entries.extend(extra);
    entries.sort_by_key(|e| e.0);
    let mut b = Vec::new();
    b.extend_from_slice(b"II*\0");
    let ifd = 8 + strip.len() as u32;
    b.extend_from_slice(&ifd.to_le_bytes());
    b.extend_from_slice(strip);
    b.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    for (tag, kind, n, value) in entries {
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&kind.to_le_bytes());
        b.extend_from_slice(&n.to_le_bytes());
        if kind == 3 && n == 1 {
            b.extend_from_slice(&(value as u16).to_le_bytes());
            b.extend_from_slice(&[0, 0]);
        } else {
            b.extend_from_slice(&value.to_le_bytes());
        }
    }
    b.extend_from_slice(&0u32.to_le_bytes());
    b
}

#[test]
fn a_hand_built_tiff_reads() {
    let strip: Vec<u8> = (0..12i16).flat_map(|v| (v * 10).to_le_bytes()).collect();
    let r = read(&hand_tiff(4, 3, 1, &strip, None, 24), "h.tif").unwrap();
    assert_eq!((r.grid.rows(), r.grid.cols()), (3, 4));
    assert_eq!(r.grid.get(2, 3), 110.0);
}

#[test]
fn hostile_tiffs_are_clear_errors() {
    let strip = vec![0u8; 24];
    let huge = read(
        &hand_tiff(1_000_000, 1_000_000, 1, &strip, None, 24),
        "h.tif",
    )
    .unwrap_err()
    .to_string();
    assert!(huge.contains("1000000x1000000"), "{huge}");
    let past_end = read(&hand_tiff(4, 3, 1, &strip, Some(1 << 20), 24), "h.tif");
    assert!(past_end.is_err(), "a strip past the end of the file read");
    let short = read(&hand_tiff(4, 3, 1, &strip[..10], None, 10), "h.tif");
    assert!(short.is_err(), "a strip shorter than its cells read");
    // 16 MiB of zeros deflated into a few kilobytes, for 12 cells.
    use std::io::Write;
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    z.write_all(&vec![0u8; 16 << 20]).unwrap();
    let bomb = z.finish().unwrap();
    assert!(bomb.len() < 100_000);
    let n = bomb.len() as u32;
    let e = read(&hand_tiff(4, 3, 8, &bomb, None, n), "h.tif")
        .unwrap_err()
        .to_string();
    assert!(e.contains("inflates past the 24 bytes"), "{e}");
    let none = read(&hand_tiff(0, 3, 1, &strip, None, 24), "h.tif");
    assert!(none.is_err(), "a 0-column image read");
    // A tie-point tag claiming 2^26 doubles (2 GiB of decoder buffer) in a tiny file.
    let lying = hand_tiff_with(4, 3, 1, &strip, None, 24, Some((33922, 12, 1 << 26, 8)));
    let e = read(&lying, "h.tif").unwrap_err().to_string();
    assert!(e.contains("claims 67108864 values"), "{e}");
}

#[test]
fn wrong_length_hgt_and_oversized_asc_are_clear_errors() {
    for len in [0, 2, 1201 * 1201 * 2 - 2, 1201 * 1201 * 2 + 2, 3601 * 2] {
        let e = read(&vec![0u8; len], "N10E010.hgt")
            .unwrap_err()
            .to_string();
        assert!(e.contains(&len.to_string()), "{len} bytes: {e}");
    }
    // A missing row: ascii_grid_centre_registration_and_errors.
    let huge = "ncols 1000000\nnrows 1000000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n";
    assert!(read(huge.as_bytes(), "h.asc").is_err());
}
