//! Conversion of grid values to the cells a file holds.

use odetlap::{RasterMeta, SampleType};

/// The nodata value to write for `meta`: its own, or the type's customary one when the
/// raster has voids but no nodata value (`None` for floats: NaN is written).
pub(crate) fn output_nodata(meta: &RasterMeta, has_voids: bool) -> Option<f64> {
    if let Some(nd) = meta.nodata {
        return Some(nd);
    }
    if !has_voids {
        return None;
    }
    match meta.sample_type {
        SampleType::I16 => Some(i16::MIN as f64),
        SampleType::U16 => Some(u16::MAX as f64),
        SampleType::I32 => Some(i32::MIN as f64),
        _ => None,
    }
}

/// Every cell as `t` holds it: voids become `nodata` (or NaN), and valid cells that would
/// equal `nodata` move one step away from it.
pub(crate) fn to_cells(values: &[f64], t: SampleType, nodata: Option<f64>) -> Vec<f64> {
    let nodata = nodata.map(|nd| t.represent(nd));
    values
        .iter()
        .map(|&v| {
            if v.is_nan() {
                return nodata.unwrap_or(f64::NAN);
            }
            let c = t.represent(v);
            match nodata {
                Some(nd) if c == nd => nudge(t, c, v),
                _ => c,
            }
        })
        .collect()
}

fn nudge(t: SampleType, c: f64, v: f64) -> f64 {
    let (lo, hi) = t.bounds();
    let step = match t {
        SampleType::F32 => (c.abs() as f32 * f32::EPSILON).max(f32::MIN_POSITIVE) as f64,
        SampleType::F64 => (c.abs() * f64::EPSILON).max(f64::MIN_POSITIVE),
        _ => 1.0,
    };
    let up = t.represent(c + step);
    let down = t.represent(c - step);
    if (v >= c && c < hi && up != c) || c <= lo {
        up
    } else {
        down
    }
}

/// Parses a nodata value written as text (GDAL_NODATA, `.asc` headers).
pub(crate) fn parse_nodata(s: &str) -> Option<f64> {
    let s = s.trim().trim_end_matches('\0').trim();
    match s.to_ascii_lowercase().as_str() {
        "nan" | "-nan" => Some(f64::NAN),
        _ => s.parse::<f64>().ok(),
    }
}

/// Formats a nodata value for GDAL_NODATA.
pub(crate) fn format_nodata(nd: f64) -> String {
    if nd.is_nan() {
        "nan".into()
    } else if nd == nd.trunc() && nd.abs() < 1e15 {
        format!("{}", nd as i64)
    } else {
        format!("{nd:e}")
    }
}

/// Marks cells equal to `nodata` (compared as `t` holds it) as void.
pub(crate) fn apply_nodata(values: &mut [f64], t: SampleType, nodata: Option<f64>) {
    if let Some(nd) = nodata {
        if nd.is_nan() {
            return;
        }
        let nd = t.represent(nd);
        for v in values.iter_mut() {
            if *v == nd {
                *v = f64::NAN;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_never_lands_on_nodata() {
        let cells = to_cells(
            &[-32768.2, f64::NAN, 5.4, -32767.6],
            SampleType::I16,
            Some(-32768.0),
        );
        assert_eq!(cells, vec![-32767.0, -32768.0, 5.0, -32767.0]);
        let cells = to_cells(&[0.2, -0.3], SampleType::I32, Some(0.0));
        assert_eq!(cells, vec![1.0, -1.0]);
        let f = to_cells(&[-9999.0], SampleType::F32, Some(-9999.0));
        assert_ne!(f[0], -9999.0);
        assert!((f[0] + 9999.0).abs() < 0.01);
    }

    #[test]
    fn nodata_text() {
        assert_eq!(parse_nodata("-32768\0"), Some(-32768.0));
        assert!(parse_nodata("nan").unwrap().is_nan());
        assert_eq!(parse_nodata("x"), None);
        assert_eq!(format_nodata(-32768.0), "-32768");
        assert_eq!(
            parse_nodata(&format_nodata(-3.4028234663852886e38)),
            Some(-3.4028234663852886e38)
        );
    }
}
