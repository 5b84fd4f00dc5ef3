//! The C API called as a C caller calls it: files written and read back, windows in
//! every type, georeferencing, metadata, and every kind of misuse and damage answered
//! with a status and a message, never a crash.

use odetlap_c::*;
use std::ffi::{c_void, CStr};
use std::ptr;

fn last_error() -> String {
    // SAFETY: the API's own string, valid until the next call on this thread.
    unsafe { CStr::from_ptr(odtl_last_error()) }
        .to_string_lossy()
        .into_owned()
}

/// A fractal int16 terrain of `rows` x `cols` with a block of voids (-32768).
fn terrain(rows: usize, cols: usize) -> Vec<i16> {
    let g = odetlap::synthetic::fractal_terrain(rows, cols, 500.0, 3);
    let mut cells: Vec<i16> = g.values().iter().map(|&v| v as i16).collect();
    for r in rows / 3..rows / 3 + 6 {
        for c in 4..20 {
            cells[r * cols + c] = -32768;
        }
    }
    cells
}

fn compress(cells: &[i16], rows: usize, cols: usize, options: &OdtlCompressOptions) -> Vec<u8> {
    let (mut out, mut len) = (ptr::null_mut(), 0);
    // SAFETY: `cells` holds rows * cols int16 cells; the rest are valid pointers.
    let s = unsafe {
        odtl_compress(
            cells.as_ptr().cast(),
            OdtlSampleType::Int16 as u32,
            rows as u64,
            cols as u64,
            options,
            &mut out,
            &mut len,
        )
    };
    assert_eq!(s, OdtlStatus::Ok, "{}", last_error());
    // SAFETY: what odtl_compress handed out.
    let bytes = unsafe { std::slice::from_raw_parts(out, len) }.to_vec();
    // SAFETY: freed once, as handed out.
    unsafe { odtl_free(out, len) };
    bytes
}

fn open(bytes: &[u8]) -> Result<*mut OdtlReader, OdtlStatus> {
    let mut r = ptr::null_mut();
    // SAFETY: `bytes` is readable; `r` writable.
    match unsafe { odtl_reader_open(bytes.as_ptr(), bytes.len(), 0, &mut r) } {
        OdtlStatus::Ok => Ok(r),
        s => {
            assert!(r.is_null());
            Err(s)
        }
    }
}

fn info(r: *const OdtlReader) -> OdtlInfo {
    let mut i = std::mem::MaybeUninit::<OdtlInfo>::uninit();
    // SAFETY: a live reader; `i` writable.
    assert_eq!(
        unsafe { odtl_reader_info(r, i.as_mut_ptr()) },
        OdtlStatus::Ok
    );
    // SAFETY: written by the call that returned Ok.
    unsafe { i.assume_init() }
}

fn read<T: Copy + Default>(
    r: *const OdtlReader,
    (row, col, rows, cols): (u64, u64, u64, u64),
    t: OdtlSampleType,
    void: f64,
) -> Result<Vec<T>, OdtlStatus> {
    let mut buf = vec![T::default(); (rows * cols) as usize];
    let bytes = std::mem::size_of_val(buf.as_slice());
    // SAFETY: a live reader; `buf` holds `bytes` writable bytes.
    let s = unsafe {
        odtl_reader_read(
            r,
            row,
            col,
            rows,
            cols,
            t as u32,
            void,
            buf.as_mut_ptr().cast::<c_void>(),
            bytes,
        )
    };
    match s {
        OdtlStatus::Ok => Ok(buf),
        s => Err(s),
    }
}

fn close(r: *mut OdtlReader) {
    // SAFETY: a reader from odtl_reader_open, closed once.
    unsafe { odtl_reader_close(r) };
}

#[test]
fn a_file_written_through_the_api_reads_back_as_the_library_decodes_it() {
    let (rows, cols) = (1100, 70);
    let cells = terrain(rows, cols);
    let options = OdtlCompressOptions {
        max_error: 2.0,
        has_nodata: 1,
        nodata: -32768.0,
        threads: 2,
        ..odtl_compress_options_default()
    };
    let bytes = compress(&cells, rows, cols, &options);
    // The same bytes as the library's, on one thread or two.
    let grid = odetlap::Grid::new(
        rows,
        cols,
        cells
            .iter()
            .map(|&v| if v == -32768 { f64::NAN } else { f64::from(v) })
            .collect(),
    )
    .unwrap();
    let meta = odetlap::RasterMeta {
        nodata: Some(-32768.0),
        ..odetlap::RasterMeta::new(odetlap::SampleType::I16)
    };
    let config = odetlap::CompressConfig::lattice()
        .with_max_error(2.0)
        .unwrap();
    assert_eq!(
        bytes,
        odetlap::compress_with(&grid, &meta, &config).unwrap().bytes
    );
    assert_eq!(
        bytes,
        compress(
            &cells,
            rows,
            cols,
            &OdtlCompressOptions {
                threads: 1,
                ..options
            }
        )
    );

    let all = odetlap::decompress(&bytes).unwrap();
    let r = open(&bytes).unwrap();
    let i = info(r);
    assert_eq!(
        (i.format_major, i.format_minor, i.rows, i.cols),
        (1, 0, 1100, 70)
    );
    assert_eq!(
        (i.sample_type, i.has_nodata, i.nodata),
        (OdtlSampleType::Int16 as u32, 1, -32768.0)
    );
    assert_eq!(
        (i.tiles_down, i.tiles_across, i.block_rows, i.block_cols),
        (2, 1, 550, 70)
    );
    assert_eq!((i.max_error_asked, i.file_bytes), (2.0, bytes.len() as u64));
    assert!(i.max_error <= 2.0 && i.rms > 0.0 && i.max_rms_asked.is_nan());
    assert_eq!((i.has_geotransform, i.epsg), (0, 0));

    let win = (360, 2, 20, 30);
    let ints: Vec<i16> = read(r, win, OdtlSampleType::Int16, -32768.0).unwrap();
    let floats: Vec<f64> = read(r, win, OdtlSampleType::Float64, f64::NAN).unwrap();
    let wide: Vec<i32> = read(r, win, OdtlSampleType::Int32, -9999.0).unwrap();
    for k in 0..600 {
        let (row, col) = (360 + k / 30, 2 + k % 30);
        let want = all.get(row, col);
        if want.is_nan() {
            assert_eq!((ints[k], wide[k]), (-32768, -9999));
            assert!(floats[k].is_nan());
        } else {
            assert_eq!(
                (f64::from(ints[k]), floats[k], f64::from(wide[k])),
                (want, want, want)
            );
        }
    }
    assert!(ints.contains(&-32768), "the window reaches the voids");

    // Overviews: 1100 rows halve twice to 275, at most 256 once more.
    assert_eq!(i.overview_count, 3);
    let mut ov = vec![0i16; 138 * 9];
    // SAFETY: a live reader; `ov` holds 138 x 9 int16 cells.
    let s = unsafe {
        odtl_reader_read_overview(
            r,
            3,
            0,
            0,
            138,
            9,
            OdtlSampleType::Int16 as u32,
            -32768.0,
            ov.as_mut_ptr().cast(),
            138 * 9 * 2,
        )
    };
    assert_eq!(s, OdtlStatus::Ok, "{}", last_error());
    // The library's overview, voids where the squares' centre cells are void.
    let lib = odetlap::Reader::new(&bytes, &odetlap::DecodeLimits::default()).unwrap();
    let want = lib.read_overview(3, odetlap::Rect::whole(138, 9)).unwrap();
    for (k, &v) in ov.iter().enumerate() {
        let centre = all.get((k / 9 * 8 + 4).min(1099), k % 9 * 8 + 4);
        let w = want.values()[k];
        assert_eq!(w.is_nan(), centre.is_nan(), "{k}");
        assert_eq!(f64::from(v), if w.is_nan() { -32768.0 } else { w }, "{k}");
    }
    // SAFETY: as above, a level past the last.
    let s = unsafe {
        odtl_reader_read_overview(
            r,
            4,
            0,
            0,
            1,
            1,
            OdtlSampleType::Int16 as u32,
            -32768.0,
            ov.as_mut_ptr().cast(),
            2,
        )
    };
    assert_eq!(s, OdtlStatus::InvalidInput);
    close(r);
}

#[test]
fn metadata_and_georeferencing_come_through() {
    // A 1-arc-second geographic grid, PixelIsPoint as SRTM is, on WGS 84.
    use odetlap::meta::tags;
    use odetlap::{GeoTag, TagValue};
    let georef = vec![
        GeoTag {
            code: tags::MODEL_PIXEL_SCALE,
            value: TagValue::Doubles(vec![1.0 / 3600.0, 1.0 / 3600.0, 0.0]),
        },
        GeoTag {
            code: tags::MODEL_TIEPOINT,
            value: TagValue::Doubles(vec![0.0, 0.0, 0.0, -72.0, 45.0, 0.0]),
        },
        GeoTag {
            code: tags::GEO_KEY_DIRECTORY,
            value: TagValue::Shorts(vec![
                1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 2, 2048, 0, 1, 4326,
            ]),
        },
    ];
    let raster = odetlap_raster::Raster {
        grid: odetlap::Grid::from_fn(1, 1, |_, _| 0.0),
        meta: odetlap::RasterMeta {
            georef: georef.clone(),
            ..odetlap::RasterMeta::new(odetlap::SampleType::I16)
        },
    };
    let mut tiff = Vec::new();
    odetlap_raster::write(&raster, odetlap_raster::Format::GeoTiff, &mut tiff).unwrap();
    let (rows, cols) = (60, 80);
    let cells: Vec<i16> = terrain(rows, cols).iter().map(|&v| v.max(0)).collect();
    let options = OdtlCompressOptions {
        georef_geotiff: tiff.as_ptr(),
        georef_geotiff_len: tiff.len(),
        ..odtl_compress_options_default()
    };
    let bytes = compress(&cells, rows, cols, &options);
    let r = open(&bytes).unwrap();
    let i = info(r);
    assert_eq!((i.has_geotransform, i.north_up, i.epsg), (1, 1, 4326));
    let d = 1.0 / 3600.0;
    // GDAL's corner convention: the centre of the top-left cell is at (-72, 45).
    assert_eq!(
        i.geotransform,
        [-72.0 - d / 2.0, d, 0.0, 45.0 + d / 2.0, 0.0, -d]
    );
    // The default target: 1% of the elevation range, recorded as the bound asked.
    let (lo, hi) = (cells.iter().min().unwrap(), cells.iter().max().unwrap());
    assert_eq!(i.max_error_asked, 0.01 * f64::from(hi - lo));
    assert!(i.max_error <= i.max_error_asked);

    let mut items = Vec::new();
    // SAFETY: a live reader.
    for k in 0..unsafe { odtl_reader_metadata_count(r) } {
        let (mut key, mut value) = (ptr::null(), ptr::null());
        // SAFETY: a live reader; key and value writable.
        assert_eq!(
            unsafe { odtl_reader_metadata(r, k, &mut key, &mut value) },
            OdtlStatus::Ok
        );
        // SAFETY: the reader's strings, alive until it closes.
        let (key, value) = unsafe { (CStr::from_ptr(key), CStr::from_ptr(value)) };
        items.push((
            key.to_str().unwrap().to_string(),
            value.to_str().unwrap().to_string(),
        ));
    }
    let get = |k: &str| items.iter().find(|i| i.0 == k).map(|i| i.1.as_str());
    assert_eq!(
        (get("FORMAT_VERSION"), get("METHOD")),
        (Some("1.0"), Some("lattice"))
    );
    assert!(get("ENCODER").unwrap().starts_with("odetlap "));
    assert!(get("LAYERS").unwrap().contains("curvature"));
    assert!(
        get("MAX_ERROR").unwrap().parse::<f64>().unwrap()
            <= get("RMS").unwrap().parse::<f64>().unwrap() * 100.0
    );
    let (mut key, mut value) = (ptr::null(), ptr::null());
    // SAFETY: as above; an index past the items.
    assert_eq!(
        unsafe { odtl_reader_metadata(r, items.len(), &mut key, &mut value) },
        OdtlStatus::InvalidArgument
    );

    // The georeferencing GeoTIFF carries the tags as the source had them.
    let (mut p, mut n) = (ptr::null_mut(), 0);
    // SAFETY: a live reader; p and n writable.
    assert_eq!(
        unsafe { odtl_reader_georef_geotiff(r, &mut p, &mut n) },
        OdtlStatus::Ok
    );
    // SAFETY: handed out by the call above.
    let carried = unsafe { std::slice::from_raw_parts(p, n) }.to_vec();
    // SAFETY: freed once.
    unsafe { odtl_free(p, n) };
    let back = odetlap_raster::read(&carried, "g.tif").unwrap();
    assert_eq!(back.meta.georef, georef);
    close(r);

    // A file without georeferencing has no GeoTIFF to give.
    let plain = compress(&cells, rows, cols, &odtl_compress_options_default());
    let r = open(&plain).unwrap();
    let (mut p, mut n) = (ptr::null_mut(), 7);
    // SAFETY: as above.
    assert_eq!(
        unsafe { odtl_reader_georef_geotiff(r, &mut p, &mut n) },
        OdtlStatus::Ok
    );
    assert!(p.is_null() && n == 0);
    close(r);
}

#[test]
fn misuse_is_a_status_with_a_message() {
    let (rows, cols) = (40, 50);
    let cells = terrain(rows, cols);
    let options = OdtlCompressOptions {
        has_nodata: 1,
        nodata: -32768.0,
        ..odtl_compress_options_default()
    };
    let bytes = compress(&cells, rows, cols, &options);
    let r = open(&bytes).unwrap();
    let (mut out, mut len) = (ptr::null_mut(), 0usize);

    // SAFETY (every call below): null pointers and bad values are what is tested; the
    // rest are valid.
    unsafe {
        assert_eq!(
            odtl_reader_open(ptr::null(), 10, 0, &mut ptr::null_mut()),
            OdtlStatus::InvalidArgument
        );
        assert_eq!(
            odtl_reader_open(bytes.as_ptr(), bytes.len(), 0, ptr::null_mut()),
            OdtlStatus::InvalidArgument
        );
        assert_eq!(
            odtl_reader_info(ptr::null(), ptr::null_mut()),
            OdtlStatus::InvalidArgument
        );
        assert!(last_error().contains("null"), "{}", last_error());
        assert_eq!(odtl_reader_metadata_count(ptr::null()), 0);
        odtl_reader_close(ptr::null_mut());
        odtl_free(ptr::null_mut(), 0);
        assert_eq!(
            odtl_compress(
                cells.as_ptr().cast(),
                9,
                40,
                50,
                ptr::null(),
                &mut out,
                &mut len
            ),
            OdtlStatus::InvalidArgument
        );
        let bad = OdtlCompressOptions {
            max_error: -1.0,
            ..odtl_compress_options_default()
        };
        assert_eq!(
            odtl_compress(cells.as_ptr().cast(), 1, 40, 50, &bad, &mut out, &mut len),
            OdtlStatus::InvalidArgument
        );
        assert!(out.is_null() && len == 0);
        let voids = vec![-32768i16; 40 * 50];
        assert_eq!(
            odtl_compress(
                voids.as_ptr().cast(),
                1,
                40,
                50,
                &options,
                &mut out,
                &mut len
            ),
            OdtlStatus::InvalidInput
        );
        assert!(last_error().contains("void"), "{}", last_error());
        assert_eq!(
            odtl_compress(
                cells.as_ptr().cast(),
                1,
                u64::MAX,
                3,
                &options,
                &mut out,
                &mut len
            ),
            OdtlStatus::InvalidArgument
        );
        let small = [0i16; 4];
        assert_eq!(
            odtl_reader_read(r, 0, 0, 3, 3, 1, -32768.0, small.as_ptr() as *mut c_void, 8),
            OdtlStatus::InvalidArgument
        );
        assert!(last_error().contains("18 bytes"), "{}", last_error());
    }
    assert_eq!(
        read::<i16>(r, (39, 0, 2, 5), OdtlSampleType::Int16, -32768.0),
        Err(OdtlStatus::InvalidInput)
    );
    assert_eq!(
        read::<i16>(r, (0, 0, 0, 5), OdtlSampleType::Int16, -32768.0),
        Err(OdtlStatus::InvalidInput)
    );
    assert_eq!(
        read::<i16>(r, (u64::MAX, 0, 2, 5), OdtlSampleType::Int16, -32768.0),
        Err(OdtlStatus::InvalidInput)
    );
    // Voids in an integer buffer need a value of the type.
    let win = (13, 0, 6, 30);
    assert_eq!(
        read::<i16>(r, win, OdtlSampleType::Int16, f64::NAN),
        Err(OdtlStatus::InvalidArgument)
    );
    assert_eq!(
        read::<u16>(r, win, OdtlSampleType::Uint16, -1.0),
        Err(OdtlStatus::InvalidArgument)
    );
    assert!(read::<f32>(r, win, OdtlSampleType::Float32, f64::NAN).unwrap()[5].is_nan());
    close(r);

    assert_eq!(open(b"GIF89a and more bytes"), Err(OdtlStatus::NotOdtl));
    assert_eq!(open(&bytes[..bytes.len() - 1]), Err(OdtlStatus::Corrupt));
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 4;
    assert_eq!(open(&flipped), Err(OdtlStatus::Corrupt));
    assert!(last_error().contains("checksum"), "{}", last_error());
    let mut newer = bytes.clone();
    newer[9] = 1; // minor version 1.1
    assert_eq!(open(&newer), Err(OdtlStatus::Unsupported));
    let mut r = ptr::null_mut();
    // SAFETY: valid pointers; a limit below the grid's 2,000 cells.
    let s = unsafe { odtl_reader_open(bytes.as_ptr(), bytes.len(), 1999, &mut r) };
    assert_eq!(s, OdtlStatus::LimitExceeded);
    assert!(last_error().contains("max_cells"), "{}", last_error());
}

#[test]
fn damaged_files_never_crash() {
    let (rows, cols) = (1100, 40);
    let cells = terrain(rows, cols);
    let options = OdtlCompressOptions {
        max_error: 3.0,
        has_nodata: 1,
        nodata: -32768.0,
        ..odtl_compress_options_default()
    };
    let bytes = compress(&cells, rows, cols, &options);
    let mut x: u64 = 12345;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 33) as usize
    };
    let (mut opened, mut read_ok) = (0, 0);
    for _ in 0..300 {
        let mut d = bytes.clone();
        for _ in 0..1 + next() % 4 {
            let i = next() % d.len();
            d[i] = next() as u8;
        }
        // Most flips break the checksum: repair it, so the damage reaches the sections.
        let n = d.len();
        let crc = crc32fast::hash(&d[..n - 4]);
        d[n - 4..].copy_from_slice(&crc.to_le_bytes());
        if let Ok(r) = open(&d) {
            opened += 1;
            if read::<f64>(r, (500, 0, 100, 40), OdtlSampleType::Float64, f64::NAN).is_ok() {
                read_ok += 1;
            }
            close(r);
        } else {
            assert!(!last_error().is_empty());
        }
    }
    assert!(
        opened > 0 && read_ok < 300,
        "{opened} opened, {read_ok} read"
    );
}
