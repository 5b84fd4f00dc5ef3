//! Raster metadata carried through compression untouched: sample type, nodata and
//! georeferencing. The core defines it; the raster crate fills it in from a file.

use crate::error::{Error, Result};

/// The numeric type of the cells of the original raster. Decompression writes this type
/// unless told otherwise.
///
/// ```
/// use odetlap::SampleType;
///
/// assert_eq!(SampleType::I16.represent(12.6), 13.0);
/// assert_eq!(SampleType::U16.represent(-4.0), 0.0); // clamped to the type's range
/// assert_eq!(SampleType::from_name("float32"), Some(SampleType::F32));
/// assert!(SampleType::I32.is_integer() && !SampleType::F64.is_integer());
/// assert_eq!(SampleType::I16.bounds(), (-32768.0, 32767.0));
/// assert!(SampleType::F32.holds(0.5) && !SampleType::F32.holds(0.1));
/// let mut cells = [1.5, -2.5, f64::NAN];
/// SampleType::I16.represent_all(&mut cells); // halves away from zero, NaN kept
/// assert_eq!(&cells[..2], &[2.0, -3.0]);
/// for t in SampleType::ALL {
///     assert_eq!(SampleType::from_code(t.code()), Some(t)); // the header's byte
///     assert_eq!(SampleType::from_name(t.name()), Some(t));
/// }
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SampleType {
    /// Signed 16-bit integer (SRTM, most DEMs).
    I16,
    /// Unsigned 16-bit integer.
    U16,
    /// Signed 32-bit integer.
    I32,
    /// 32-bit IEEE float.
    F32,
    /// 64-bit IEEE float.
    F64,
}

impl SampleType {
    /// All sample types, in code order.
    pub const ALL: [SampleType; 5] = [
        SampleType::I16,
        SampleType::U16,
        SampleType::I32,
        SampleType::F32,
        SampleType::F64,
    ];

    /// The byte code of this type in the `.odtl` header.
    pub fn code(self) -> u8 {
        match self {
            SampleType::I16 => 1,
            SampleType::U16 => 2,
            SampleType::I32 => 3,
            SampleType::F32 => 4,
            SampleType::F64 => 5,
        }
    }

    /// The type with header code `code`.
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.code() == code)
    }

    /// Lowercase name (`int16`, `uint16`, `int32`, `float32`, `float64`).
    pub fn name(self) -> &'static str {
        match self {
            SampleType::I16 => "int16",
            SampleType::U16 => "uint16",
            SampleType::I32 => "int32",
            SampleType::F32 => "float32",
            SampleType::F64 => "float64",
        }
    }

    /// Parses a name as given by [`SampleType::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// True for the integer types.
    pub fn is_integer(self) -> bool {
        matches!(self, SampleType::I16 | SampleType::U16 | SampleType::I32)
    }

    /// Smallest and largest value the type holds.
    pub fn bounds(self) -> (f64, f64) {
        match self {
            SampleType::I16 => (i16::MIN as f64, i16::MAX as f64),
            SampleType::U16 => (0.0, u16::MAX as f64),
            SampleType::I32 => (i32::MIN as f64, i32::MAX as f64),
            SampleType::F32 => (-(f32::MAX as f64), f32::MAX as f64),
            SampleType::F64 => (f64::MIN, f64::MAX),
        }
    }

    /// The value a cell holding `v` gets when written in this type: rounded to the
    /// nearest integer (ties away from zero) and clamped for integer types, rounded to
    /// the nearest `f32` for `F32`. NaN stays NaN.
    pub fn represent(self, v: f64) -> f64 {
        if v.is_nan() {
            return v;
        }
        let (lo, hi) = self.bounds();
        match self {
            SampleType::F32 => (v.clamp(lo, hi) as f32) as f64,
            SampleType::F64 => v,
            _ => round(v).clamp(lo, hi),
        }
    }

    /// [`Self::represent`] of every value of `values`, in place (the type matched once,
    /// not once a cell).
    pub fn represent_all(self, values: &mut [f64]) {
        let (lo, hi) = self.bounds();
        match self {
            SampleType::F64 => {}
            SampleType::F32 => values.iter_mut().for_each(|v| {
                if !v.is_nan() {
                    *v = (v.clamp(lo, hi) as f32) as f64;
                }
            }),
            // NaN stays NaN through both (the same bits), so the loop has no branch but
            // its own (cachegrind: about 16 instructions a cell; not vectorised).
            SampleType::I16 | SampleType::U16 | SampleType::I32 => {
                values.iter_mut().for_each(|v| *v = round(*v).clamp(lo, hi))
            }
        }
    }

    /// True when `v` is exactly representable in this type.
    pub fn holds(self, v: f64) -> bool {
        self.represent(v) == v
    }
}

/// One GeoTIFF-style metadata tag. The raster crate maps `.hgt` and `.asc`
/// georeferencing onto the same tags, so one model covers every input format.
///
/// ```
/// use odetlap::meta::tags;
/// use odetlap::{GeoTag, TagValue};
///
/// // A 1-arc-second grid whose top-left corner is 72 W, 45 N, on WGS 84 (EPSG 4326).
/// let georef = vec![
///     GeoTag { code: tags::MODEL_PIXEL_SCALE, value: TagValue::Doubles(vec![1.0 / 3600.0, 1.0 / 3600.0, 0.0]) },
///     GeoTag { code: tags::MODEL_TIEPOINT, value: TagValue::Doubles(vec![0.0, 0.0, 0.0, -72.0, 45.0, 0.0]) },
///     GeoTag { code: tags::GEO_KEY_DIRECTORY, value: TagValue::Shorts(vec![1, 1, 0, 2, 1024, 0, 1, 2, 2048, 0, 1, 4326]) },
///     GeoTag { code: tags::GEO_ASCII_PARAMS, value: TagValue::Ascii("WGS 84|".into()) },
/// ];
/// assert!(matches!(&georef[1].value, TagValue::Doubles(v) if v[3] == -72.0));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub enum TagValue {
    /// A list of unsigned 16-bit values (GeoKeyDirectory).
    Shorts(Vec<u16>),
    /// A list of doubles (ModelPixelScale, ModelTiepoint, ModelTransformation, GeoDoubleParams).
    Doubles(Vec<f64>),
    /// An ASCII string (GeoAsciiParams), without the terminating NUL.
    Ascii(String),
}

/// A georeferencing tag: TIFF tag number and value (an example at [`TagValue`]).
#[derive(Debug, Clone, PartialEq)]
pub struct GeoTag {
    /// TIFF tag number, for example 33550 (ModelPixelScale).
    pub code: u16,
    /// The tag's value.
    pub value: TagValue,
}

/// TIFF tag numbers of the GeoTIFF georeferencing tags.
pub mod tags {
    /// ModelPixelScaleTag.
    pub const MODEL_PIXEL_SCALE: u16 = 33550;
    /// ModelTiepointTag.
    pub const MODEL_TIEPOINT: u16 = 33922;
    /// ModelTransformationTag.
    pub const MODEL_TRANSFORMATION: u16 = 34264;
    /// GeoKeyDirectoryTag.
    pub const GEO_KEY_DIRECTORY: u16 = 34735;
    /// GeoDoubleParamsTag.
    pub const GEO_DOUBLE_PARAMS: u16 = 34736;
    /// GeoAsciiParamsTag.
    pub const GEO_ASCII_PARAMS: u16 = 34737;
    /// GDAL_NODATA (ASCII); kept in [`super::RasterMeta::nodata`] instead of here.
    pub const GDAL_NODATA: u16 = 42113;
}

/// Everything about a raster except its cell values: it goes into the file and comes
/// back out of it.
///
/// ```
/// use odetlap::{compress_with, decompress_with, CompressConfig, DecodeLimits, GeoTag, Grid, RasterMeta, SampleType, TagValue};
///
/// let meta = RasterMeta {
///     nodata: Some(-32768.0),
///     georef: vec![GeoTag { code: 33550, value: TagValue::Doubles(vec![30.0, 30.0, 0.0]) }],
///     ..RasterMeta::new(SampleType::I16)
/// };
/// let grid = Grid::from_fn(20, 30, |r, c| if r == c { f64::NAN } else { (r + 2 * c) as f64 });
/// let file = compress_with(&grid, &meta, &CompressConfig::default())?.bytes;
/// let back = decompress_with(&file, &DecodeLimits::default())?;
/// assert_eq!(back.meta, meta);
/// assert!(back.grid.get(7, 7).is_nan());
/// assert_eq!(back.meta.tag(33550), Some(&TagValue::Doubles(vec![30.0, 30.0, 0.0])));
/// let bad = RasterMeta { nodata: Some(-1.0), ..RasterMeta::new(SampleType::U16) };
/// assert!(bad.validate().is_err()); // uint16 cannot hold -1
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct RasterMeta {
    /// Cell type of the original.
    pub sample_type: SampleType,
    /// The nodata value written into void cells, if the original had one. Float rasters
    /// without one mark voids with NaN.
    pub nodata: Option<f64>,
    /// Georeferencing tags, in the order they are written back.
    pub georef: Vec<GeoTag>,
}

impl RasterMeta {
    /// Metadata for a raster of `sample_type` without nodata or georeferencing.
    pub fn new(sample_type: SampleType) -> Self {
        Self {
            sample_type,
            nodata: None,
            georef: Vec::new(),
        }
    }

    /// The tag with number `code`, if present.
    pub fn tag(&self, code: u16) -> Option<&TagValue> {
        self.georef
            .iter()
            .find(|t| t.code == code)
            .map(|t| &t.value)
    }

    /// Checks that the nodata value fits the sample type.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a nodata value the sample type cannot hold.
    pub fn validate(&self) -> Result<()> {
        if let Some(nd) = self.nodata {
            if !nd.is_nan() && !self.sample_type.holds(nd) {
                return Err(Error::input(format!(
                    "nodata value {nd} is not representable as {}",
                    self.sample_type.name()
                )));
            }
        }
        Ok(())
    }
}

/// `x.round()` (halves away from zero), bit for bit, without the library call that
/// `f64::round` makes on CPUs the build does not assume SSE4.1 of: the searches round
/// every cell of every candidate several times. Floating-point only (no conversion to an
/// integer and back, which saturates and costs several instructions).
#[inline]
pub(crate) fn round(x: f64) -> f64 {
    // 2^52: from there every `f64` is a whole number (and NaN and the infinities stay).
    const WHOLE: f64 = 4_503_599_627_370_496.0;
    let a = x.abs();
    if a.is_nan() || a >= WHOLE {
        return x;
    }
    // `a + 2^52` lies in [2^52, 2^53), where the spacing is 1: the addition rounds `a`
    // to a whole number, halves to even, and the subtraction is exact.
    let r = (a + WHOLE) - WHOLE;
    // A half that went down to even goes up instead (`a − r` is exact).
    let r = if a - r == 0.5 { r + 1.0 } else { r };
    r.copysign(x)
}

/// The finest value step the encoders take on their own for a grid of `sample_type`
/// whose largest magnitude is `largest`: a unit for integer rasters, a thousandth for
/// floats, and never so fine that a value overflows the 32 bits it is coded in (a grid
/// near 1e15 that a lattice fits exactly): 2^30 steps for the largest value.
pub(crate) fn finest_step(sample_type: SampleType, largest: f64) -> f64 {
    let floor: f64 = if sample_type.is_integer() { 1.0 } else { 1e-3 };
    floor.max(largest / f64::from(1u32 << 30))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn representing_a_slice_is_representing_each_value() {
        let xs = [
            0.0,
            -0.0,
            0.5,
            -2.5,
            1e-300,
            3.000_000_1,
            -40_000.4,
            70_000.6,
            3e9,
            -3e9,
            1e39,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for t in SampleType::ALL {
            let mut all = xs;
            t.represent_all(&mut all);
            for (&x, &got) in xs.iter().zip(&all) {
                let want = t.represent(x);
                assert!(
                    got.to_bits() == want.to_bits(),
                    "{t:?} {x}: {got} against {want}"
                );
            }
        }
    }

    #[test]
    fn round_is_f64_round() {
        let mut xs = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.499_999_999_999_999_94,
            -0.499_999_999_999_999_94,
            4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            -4_503_599_627_370_495.5,
            9.007e15,
            1e300,
            f64::MIN_POSITIVE,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let mut v = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..100_000 {
            v ^= v << 13;
            v ^= v >> 7;
            v ^= v << 17;
            xs.push((v as i64 as f64) / 2f64.powi((v % 60) as i32));
            xs.push(f64::from_bits(v));
        }
        for x in xs {
            let (a, b) = (round(x), x.round());
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{x:e}: {a} {b}"
            );
        }
    }
}
