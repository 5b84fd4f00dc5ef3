//! ESRI ASCII grid (`.asc`): a header of `ncols`, `nrows`, `xllcorner|xllcenter`,
//! `yllcorner|yllcenter`, `cellsize` (or GDAL's `dx`/`dy`) and optional `NODATA_value`,
//! then the rows north first. Integer files read as int32 and float files as float32, as
//! GDAL does. The format carries no CRS.

use crate::error::{RasterError, Result};
use crate::georef::GeoTransform;
use crate::samples::{apply_nodata, output_nodata, parse_nodata, to_cells};
use crate::Raster;
use odetlap::{Grid, RasterMeta, SampleType};
use std::fmt::Write as _;

const FMT: &str = "ESRI ASCII grid";

pub(crate) fn read(bytes: &[u8]) -> Result<Raster> {
    let text = std::str::from_utf8(bytes).map_err(|_| RasterError::format(FMT, "not text"))?;
    let mut tokens = text.split_ascii_whitespace().peekable();
    let mut header: Vec<(String, String)> = Vec::new();
    while let Some(&tok) = tokens.peek() {
        if !tok.starts_with(|c: char| c.is_ascii_alphabetic()) || tok.eq_ignore_ascii_case("nan") {
            break;
        }
        tokens.next();
        let value = tokens
            .next()
            .ok_or_else(|| RasterError::format(FMT, format!("header key {tok} has no value")))?;
        header.push((tok.to_ascii_lowercase(), value.to_string()));
    }
    let get = |k: &str| {
        header
            .iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
    };
    let num = |k: &str| -> Result<Option<f64>> {
        get(k)
            .map(|v| {
                v.parse::<f64>()
                    .map_err(|_| RasterError::format(FMT, format!("{k} = {v:?} is not a number")))
            })
            .transpose()
    };
    let dim = |k: &str| -> Result<usize> {
        let v = get(k).ok_or_else(|| RasterError::format(FMT, format!("header has no {k}")))?;
        v.parse::<usize>().ok().filter(|&n| n > 0).ok_or_else(|| {
            RasterError::format(FMT, format!("{k} = {v:?} is not a positive integer"))
        })
    };
    let cols = dim("ncols")?;
    let rows = dim("nrows")?;
    let (dx, dy) = match (num("cellsize")?, num("dx")?, num("dy")?) {
        (Some(c), _, _) => (c, c),
        (None, Some(dx), Some(dy)) => (dx, dy),
        _ => return Err(RasterError::format(FMT, "header has no cellsize")),
    };
    if !(dx > 0.0 && dy > 0.0 && dx.is_finite() && dy.is_finite()) {
        return Err(RasterError::format(
            FMT,
            format!("cell size {dx} x {dy} is not positive"),
        ));
    }
    // The lower-left origin, given as a cell corner or a cell centre.
    let origin = |axis: &str| -> Result<(f64, bool)> {
        match (
            num(&format!("{axis}llcorner"))?,
            num(&format!("{axis}llcenter"))?,
        ) {
            (Some(v), _) => Ok((v, false)),
            (None, Some(v)) => Ok((v, true)),
            _ => Err(RasterError::format(
                FMT,
                format!("header has no {axis}llcorner or {axis}llcenter"),
            )),
        }
    };
    let (x, x_centre) = origin("x")?;
    let (y, y_centre) = origin("y")?;
    let nodata = match get("nodata_value") {
        Some(s) => Some(parse_nodata(s).ok_or_else(|| {
            RasterError::format(FMT, format!("NODATA_value {s:?} is not a number"))
        })?),
        None => None,
    };
    let n = rows
        .checked_mul(cols)
        .filter(|&n| n <= bytes.len() / 2 + 1)
        .ok_or_else(|| {
            RasterError::format(
                FMT,
                format!("{rows}x{cols} cells cannot fit in {} bytes", bytes.len()),
            )
        })?;
    let mut values = Vec::with_capacity(n);
    let mut is_float = false;
    for tok in tokens {
        if values.len() == n {
            return Err(RasterError::format(
                FMT,
                format!("more than the {n} values of {rows}x{cols} cells"),
            ));
        }
        let v: f64 = tok.parse().map_err(|_| {
            RasterError::format(
                FMT,
                format!("value {tok:?} (cell {}) is not a number", values.len()),
            )
        })?;
        is_float |= tok.contains(['.', 'e', 'E', 'n', 'N']);
        values.push(v);
    }
    if values.len() != n {
        return Err(RasterError::format(
            FMT,
            format!(
                "{} values for {rows}x{cols} cells (expected {n}; a row is missing?)",
                values.len()
            ),
        ));
    }
    let sample_type = if is_float {
        SampleType::F32
    } else {
        SampleType::I32
    };
    if !is_float && values.iter().any(|&v| !SampleType::I32.holds(v)) {
        return Err(RasterError::format(
            FMT,
            "integer value outside the int32 range",
        ));
    }
    if is_float {
        values
            .iter_mut()
            .for_each(|v| *v = SampleType::F32.represent(*v));
    }
    for v in values.iter_mut() {
        if v.is_infinite() {
            *v = f64::NAN;
        }
    }
    apply_nodata(&mut values, sample_type, nodata);
    let x0 = if x_centre { x - 0.5 * dx } else { x };
    let y_bottom = if y_centre { y - 0.5 * dy } else { y };
    let gt = GeoTransform {
        x0,
        dx,
        rx: 0.0,
        y0: y_bottom + rows as f64 * dy,
        ry: 0.0,
        dy: -dy,
    };
    let nodata = nodata
        .filter(|nd| !nd.is_nan() || is_float)
        .map(|nd| sample_type.represent(nd));
    let meta = RasterMeta {
        sample_type,
        nodata,
        georef: gt.to_tags(&[], false),
    };
    meta.validate()?;
    Ok(Raster {
        grid: Grid::new(rows, cols, values)?,
        meta,
    })
}

pub(crate) fn write(raster: &Raster, out: &mut Vec<u8>) -> Result<()> {
    let g = &raster.grid;
    let meta = &raster.meta;
    let gt = GeoTransform::from_meta(meta).unwrap_or(GeoTransform {
        x0: 0.0,
        dx: 1.0,
        rx: 0.0,
        y0: g.rows() as f64,
        ry: 0.0,
        dy: -1.0,
    });
    if !gt.is_north_up() {
        return Err(RasterError::unsupported(
            FMT,
            "a rotated geotransform cannot be written as .asc",
        ));
    }
    let has_voids = g.values().iter().any(|v| v.is_nan());
    let nodata = output_nodata(meta, has_voids).or(has_voids.then_some(-9999.0));
    let t = meta.sample_type;
    let cells = to_cells(g.values(), t, nodata);
    let mut s = String::with_capacity(g.len() * 6 + 200);
    let _ = writeln!(s, "ncols        {}", g.cols());
    let _ = writeln!(s, "nrows        {}", g.rows());
    let _ = writeln!(s, "xllcorner    {}", gt.x0);
    let _ = writeln!(s, "yllcorner    {}", gt.y0 + g.rows() as f64 * gt.dy);
    if (gt.dx + gt.dy).abs() <= 1e-12 * gt.dx.abs() {
        let _ = writeln!(s, "cellsize     {}", gt.dx);
    } else {
        let _ = writeln!(s, "dx           {}", gt.dx);
        let _ = writeln!(s, "dy           {}", -gt.dy);
    }
    if let Some(nd) = nodata {
        let _ = writeln!(s, "NODATA_value {}", fmt_value(nd, t));
    }
    for row in cells.chunks(g.cols()) {
        for (i, &v) in row.iter().enumerate() {
            if i > 0 {
                s.push(' ');
            }
            s.push_str(&fmt_value(v, t));
        }
        s.push('\n');
    }
    out.extend_from_slice(s.as_bytes());
    Ok(())
}

fn fmt_value(v: f64, t: SampleType) -> String {
    if t.is_integer() {
        format!("{}", v as i64)
    } else if v.is_nan() {
        "nan".into()
    } else if t == SampleType::F32 {
        let f = v as f32;
        if f == f.trunc() && f.abs() < 1e7 {
            format!("{f:.1}")
        } else {
            format!("{f}")
        }
    } else if v == v.trunc() && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}
