//! GeoTIFF: single-band int16, uint16, int32, float32 and float64 rasters, striped or
//! tiled, uncompressed, deflate or LZW, with the georeferencing tags and GDAL_NODATA.

use crate::error::{RasterError, Result};
use crate::samples::{apply_nodata, format_nodata, output_nodata, parse_nodata, to_cells};
use crate::Raster;
use odetlap::meta::tags;
use odetlap::{GeoTag, Grid, RasterMeta, SampleType, TagValue};
use std::io::Cursor;
use tiff::decoder::{Decoder, DecodingResult};
use tiff::encoder::TiffEncoder;
use tiff::tags::{Predictor, Tag};

const FMT: &str = "GeoTIFF";

/// The tags carried from input to output, in the order they are written.
const GEO_TAGS: [u16; 6] = [
    tags::MODEL_PIXEL_SCALE,
    tags::MODEL_TIEPOINT,
    tags::MODEL_TRANSFORMATION,
    tags::GEO_KEY_DIRECTORY,
    tags::GEO_DOUBLE_PARAMS,
    tags::GEO_ASCII_PARAMS,
];

/// Most cells a GeoTIFF may have: 2^28, the largest grid the `.odtl` decoder accepts by
/// default (2 GiB as f64). Checked before the image is read, so a header claiming
/// 10^6 x 10^6 cells is refused at once.
pub(crate) const MAX_CELLS: u64 = 1 << 28;

/// A tag's value, refused when its count claims more values than the file has bytes: the
/// TIFF decoder sizes its buffer from the count before reading (a 3 KB file claiming
/// 67 million doubles would take 2 GiB; found by fuzzing).
fn find_tag(
    dec: &mut Decoder<Cursor<&[u8]>>,
    tag: Tag,
    file_len: u64,
) -> Result<Option<tiff::decoder::ifd::Value>> {
    if let Some(e) = dec.image_ifd().find_entry(tag) {
        if e.count() > file_len {
            return Err(RasterError::format(
                FMT,
                format!(
                    "tag {} claims {} values in a file of {file_len} bytes",
                    tag.to_u16(),
                    e.count()
                ),
            ));
        }
    }
    Ok(dec.find_tag(tag)?)
}

/// Every strip or tile must lie inside the file, and uncompressed ones must hold all
/// their cells: the TIFF decoder would otherwise read on past a short strip into
/// whatever follows it, and return those bytes as elevations.
fn check_chunks(
    dec: &mut Decoder<Cursor<&[u8]>>,
    file: &[u8],
    (width, height): (u32, u32),
) -> Result<()> {
    let file_len = file.len() as u64;
    let cells = width as u64 * height as u64;
    let tiled = dec.image_ifd().find_entry(Tag::TileOffsets).is_some();
    let (offsets, counts) = if tiled {
        (Tag::TileOffsets, Tag::TileByteCounts)
    } else {
        (Tag::StripOffsets, Tag::StripByteCounts)
    };
    let at = match find_tag(dec, offsets, file_len)? {
        Some(v) => v.into_u64_vec()?,
        None => return Err(RasterError::format(FMT, "no strip or tile offsets")),
    };
    let len = match find_tag(dec, counts, file_len)? {
        Some(v) => v.into_u64_vec()?,
        None => return Err(RasterError::format(FMT, "no strip or tile byte counts")),
    };
    if at.len() != len.len() {
        return Err(RasterError::format(
            FMT,
            format!("{} chunk offsets for {} byte counts", at.len(), len.len()),
        ));
    }
    for (i, (&a, &n)) in at.iter().zip(&len).enumerate() {
        if a.checked_add(n).is_none_or(|end| end > file_len) {
            return Err(RasterError::format(
                FMT,
                format!("chunk {i} ({n} bytes at {a}) ends past the file's {file_len} bytes"),
            ));
        }
    }
    let compression = match find_tag(dec, Tag::Compression, file_len)? {
        Some(v) => v.into_u16()?,
        None => 1,
    };
    let bits = match find_tag(dec, Tag::BitsPerSample, file_len)? {
        Some(v) => v.into_u16()? as u64,
        None => 1,
    };
    let stored: u64 = len.iter().sum();
    if compression == 1 && stored < cells * bits / 8 {
        return Err(RasterError::format(
            FMT,
            format!(
                "uncompressed chunks hold {stored} bytes, {cells} cells of {bits} bits need {}",
                cells * bits / 8
            ),
        ));
    }
    // Deflate (8, or 32946 of old): a chunk must not inflate past its cells. The decoder
    // would stop at what it needs, so this costs no memory, but such a file is damaged.
    if compression == 8 || compression == 32946 {
        let (cw, ch) = if tiled {
            let w = find_tag(dec, Tag::TileWidth, file_len)?.map(|v| v.into_u64());
            let h = find_tag(dec, Tag::TileLength, file_len)?.map(|v| v.into_u64());
            match (w, h) {
                (Some(w), Some(h)) => (w?, h?),
                _ => return Err(RasterError::format(FMT, "tiles without a tile size")),
            }
        } else {
            let rows = match find_tag(dec, Tag::RowsPerStrip, file_len)? {
                Some(v) => v.into_u64()?.min(height as u64),
                None => height as u64,
            };
            (width as u64, rows)
        };
        let chunk = cw.saturating_mul(ch).saturating_mul(bits).div_ceil(8);
        for (i, (&a, &n)) in at.iter().zip(&len).enumerate() {
            let data = &file[a as usize..(a + n) as usize];
            let mut z = std::io::Read::take(flate2::read::ZlibDecoder::new(data), chunk + 1);
            // A stream that breaks is the TIFF decoder's to report.
            if let Ok(got) = std::io::copy(&mut z, &mut std::io::sink()) {
                if got > chunk {
                    return Err(RasterError::format(
                        FMT,
                        format!("chunk {i} inflates past the {chunk} bytes of its cells"),
                    ));
                }
            }
        }
    }
    Ok(())
}

pub(crate) fn read(bytes: &[u8]) -> Result<Raster> {
    // The decoder's own limits sized for MAX_CELLS of the widest type (8 bytes a cell).
    let mut limits = tiff::decoder::Limits::default();
    limits.decoding_buffer_size = (MAX_CELLS * 8) as usize;
    let mut dec = Decoder::new(Cursor::new(bytes))?.with_limits(limits);
    let (width, height) = dec.dimensions()?;
    let cells = width as u64 * height as u64;
    if cells > MAX_CELLS {
        return Err(RasterError::unsupported(
            FMT,
            format!("{height}x{width} cells ({cells}); the most read is {MAX_CELLS}"),
        ));
    }
    if cells == 0 {
        return Err(RasterError::format(FMT, format!("{height}x{width} cells")));
    }
    let file_len = bytes.len() as u64;
    check_chunks(&mut dec, bytes, (width, height))?;
    match dec.colortype()? {
        tiff::ColorType::Gray(_) => {}
        other => {
            return Err(RasterError::unsupported(
                FMT,
                format!("{other:?} images; only single-band elevation rasters are read"),
            ))
        }
    }
    let mut georef = Vec::new();
    for code in GEO_TAGS {
        let Some(v) = find_tag(&mut dec, Tag::Unknown(code), file_len)? else {
            continue;
        };
        let value = match code {
            tags::GEO_KEY_DIRECTORY => TagValue::Shorts(v.into_u16_vec()?),
            tags::GEO_ASCII_PARAMS => {
                TagValue::Ascii(v.into_string()?.trim_end_matches('\0').to_string())
            }
            _ => TagValue::Doubles(v.into_f64_vec()?),
        };
        georef.push(GeoTag { code, value });
    }
    let nodata = match find_tag(&mut dec, Tag::Unknown(tags::GDAL_NODATA), file_len)? {
        Some(v) => {
            let s = v.into_string()?;
            Some(parse_nodata(&s).ok_or_else(|| {
                RasterError::format(FMT, format!("GDAL_NODATA {s:?} is not a number"))
            })?)
        }
        None => None,
    };
    let image = dec.read_image()?;
    let (sample_type, mut values): (SampleType, Vec<f64>) = match image {
        DecodingResult::I16(v) => (SampleType::I16, v.into_iter().map(f64::from).collect()),
        DecodingResult::U16(v) => (SampleType::U16, v.into_iter().map(f64::from).collect()),
        DecodingResult::I32(v) => (SampleType::I32, v.into_iter().map(f64::from).collect()),
        DecodingResult::F32(v) => (SampleType::F32, v.into_iter().map(f64::from).collect()),
        DecodingResult::F64(v) => (SampleType::F64, v),
        other => {
            return Err(RasterError::unsupported(
                FMT,
                format!(
                    "sample type {}; supported: int16, uint16, int32, float32, float64",
                    result_type_name(&other)
                ),
            ))
        }
    };
    let (rows, cols) = (height as usize, width as usize);
    if values.len() != rows * cols {
        return Err(RasterError::unsupported(
            FMT,
            format!(
                "{} samples for {rows}x{cols} cells; only one band is read",
                values.len()
            ),
        ));
    }
    // Infinite floats are not elevations: treat them as voids like NaN.
    for v in values.iter_mut() {
        if v.is_infinite() {
            *v = f64::NAN;
        }
    }
    let nodata = nodata.filter(|nd| !nd.is_nan() || !sample_type.is_integer());
    apply_nodata(&mut values, sample_type, nodata);
    let meta = RasterMeta {
        sample_type,
        nodata,
        georef,
    };
    meta.validate()?;
    Ok(Raster {
        grid: Grid::new(rows, cols, values)?,
        meta,
    })
}

fn result_type_name(r: &DecodingResult) -> &'static str {
    match r {
        DecodingResult::U8(_) => "uint8",
        DecodingResult::I8(_) => "int8",
        DecodingResult::U32(_) => "uint32",
        DecodingResult::U64(_) => "uint64",
        DecodingResult::I64(_) => "int64",
        DecodingResult::F16(_) => "float16",
        _ => "unknown",
    }
}

/// Bytes of samples a strip holds, about (at least one row): small enough that the
/// strips of a large grid are deflated on all threads at once.
const STRIP_BYTES: usize = 256 * 1024;

/// Deflate level of the strips (6, the tiff crate's "balanced").
const DEFLATE_LEVEL: u32 = 6;

/// Writes a striped, deflated GeoTIFF in the machine's byte order (as the TIFF header
/// says), with the horizontal predictor for integer samples; the strips are compressed in
/// parallel.
pub(crate) fn write(raster: &Raster, out: &mut Vec<u8>) -> Result<()> {
    use rayon::prelude::*;
    use std::io::Write;
    let grid = &raster.grid;
    let meta = &raster.meta;
    let t = meta.sample_type;
    let has_voids = grid.values().iter().any(|v| v.is_nan());
    let nodata = output_nodata(meta, has_voids);
    let cells = to_cells(grid.values(), t, nodata);
    let (rows, cols) = (grid.rows(), grid.cols());
    let (bits, format) = bits_and_format(t, FMT)?;
    let row_bytes = cols * bits as usize / 8;
    let strip_rows = STRIP_BYTES.div_ceil(row_bytes.max(1)).clamp(1, rows.max(1));
    let strips: Vec<Vec<u8>> = cells
        .par_chunks(strip_rows * cols)
        .map(|chunk| {
            let mut enc = flate2::write::ZlibEncoder::new(
                Vec::new(),
                flate2::Compression::new(DEFLATE_LEVEL),
            );
            let raw = strip_samples(chunk, cols, t);
            enc.write_all(&raw).expect("writing to memory");
            enc.finish().expect("writing to memory")
        })
        .collect();
    let mut cursor = Cursor::new(std::mem::take(out));
    {
        let mut enc = TiffEncoder::new(&mut cursor)?;
        let mut dir = enc.image_directory()?;
        let mut offsets = Vec::with_capacity(strips.len());
        let mut counts = Vec::with_capacity(strips.len());
        for strip in &strips {
            offsets.push(
                u32::try_from(dir.write_data(&strip[..])?)
                    .map_err(|_| RasterError::unsupported(FMT, "writing a GeoTIFF over 4 GiB"))?,
            );
            counts.push(strip.len() as u32);
        }
        dir.write_tag(Tag::ImageWidth, cols as u32)?;
        dir.write_tag(Tag::ImageLength, rows as u32)?;
        dir.write_tag(Tag::BitsPerSample, bits)?;
        dir.write_tag(Tag::Compression, 8u16)?;
        dir.write_tag(Tag::PhotometricInterpretation, 1u16)?;
        dir.write_tag(Tag::StripOffsets, &offsets[..])?;
        dir.write_tag(Tag::SamplesPerPixel, 1u16)?;
        dir.write_tag(Tag::RowsPerStrip, strip_rows as u32)?;
        dir.write_tag(Tag::StripByteCounts, &counts[..])?;
        dir.write_tag(Tag::PlanarConfiguration, 1u16)?;
        let predictor = if t.is_integer() {
            Predictor::Horizontal
        } else {
            Predictor::None
        };
        dir.write_tag(Tag::Predictor, predictor.to_u16())?;
        dir.write_tag(Tag::SampleFormat, format)?;
        write_tags(&mut dir, meta, nodata)?;
        dir.finish()?;
    }
    *out = cursor.into_inner();
    Ok(())
}

/// TIFF's BitsPerSample and SampleFormat of `t` (`what`: the format written, for the
/// error).
pub(crate) fn bits_and_format(t: SampleType, what: &'static str) -> Result<(u16, u16)> {
    Ok(match t {
        SampleType::I16 => (16, 2),
        SampleType::U16 => (16, 1),
        SampleType::I32 => (32, 2),
        SampleType::F32 => (32, 3),
        SampleType::F64 => (64, 3),
        _ => {
            return Err(RasterError::unsupported(
                what,
                format!("writing {}", t.name()),
            ))
        }
    })
}

/// A strip's samples (whole rows of `cols` cells) in the machine's byte order, integers
/// differenced along each row (TIFF predictor 2, wrapping).
fn strip_samples(cells: &[f64], cols: usize, t: SampleType) -> Vec<u8> {
    macro_rules! ints {
        ($ty:ty) => {{
            let mut out = Vec::with_capacity(cells.len() * std::mem::size_of::<$ty>());
            for row in cells.chunks(cols) {
                let mut prev: $ty = 0;
                for &v in row {
                    let x = v as $ty;
                    out.extend_from_slice(&x.wrapping_sub(prev).to_ne_bytes());
                    prev = x;
                }
            }
            out
        }};
    }
    match t {
        SampleType::I16 => ints!(i16),
        SampleType::U16 => ints!(u16),
        SampleType::I32 => ints!(i32),
        SampleType::F32 => cells
            .iter()
            .flat_map(|&v| (v as f32).to_ne_bytes())
            .collect(),
        _ => cells.iter().flat_map(|&v| v.to_ne_bytes()).collect(),
    }
}

fn write_tags<W: std::io::Write + std::io::Seek, K: tiff::encoder::TiffKind>(
    dir: &mut tiff::encoder::DirectoryEncoder<'_, W, K>,
    meta: &RasterMeta,
    nodata: Option<f64>,
) -> Result<()> {
    for tag in &meta.georef {
        let t = Tag::Unknown(tag.code);
        match &tag.value {
            TagValue::Shorts(v) => dir.write_tag(t, &v[..])?,
            TagValue::Doubles(v) => dir.write_tag(t, &v[..])?,
            TagValue::Ascii(s) => dir.write_tag(t, s.as_str())?,
        }
    }
    if let Some(nd) = nodata {
        dir.write_tag(Tag::Unknown(tags::GDAL_NODATA), format_nodata(nd).as_str())?;
    }
    Ok(())
}
