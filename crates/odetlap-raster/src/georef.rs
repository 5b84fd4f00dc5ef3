//! The affine geotransform (GDAL convention: corner of the top-left cell) and its mapping
//! to and from the GeoTIFF tags kept in [`RasterMeta::georef`].

use odetlap::meta::tags;
use odetlap::{GeoTag, RasterMeta, TagValue};

/// GeoKey GTRasterTypeGeoKey.
const GT_RASTER_TYPE: u16 = 1025;
/// GeoKey GTModelTypeGeoKey.
const GT_MODEL_TYPE: u16 = 1024;
/// GeoKey GeographicTypeGeoKey.
const GEOGRAPHIC_TYPE: u16 = 2048;

/// `x = x0 + col·dx + row·rx`, `y = y0 + col·ry + row·dy`, at cell corners (the GDAL
/// geotransform, `(x0, dx, rx, y0, ry, dy)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoTransform {
    /// X of the top-left corner of the top-left cell.
    pub x0: f64,
    /// X step per column.
    pub dx: f64,
    /// X step per row (rotation; 0 for north-up).
    pub rx: f64,
    /// Y of the top-left corner of the top-left cell.
    pub y0: f64,
    /// Y step per column (rotation; 0 for north-up).
    pub ry: f64,
    /// Y step per row (negative for north-up).
    pub dy: f64,
}

impl GeoTransform {
    /// The transform described by the GeoTIFF tags of `meta`, as GDAL reads it
    /// (PixelIsPoint rasters are shifted half a cell to corner convention).
    pub fn from_meta(meta: &RasterMeta) -> Option<GeoTransform> {
        let doubles = |code| match meta.tag(code) {
            Some(TagValue::Doubles(v)) => Some(v.as_slice()),
            _ => None,
        };
        let mut gt = if let Some(m) = doubles(tags::MODEL_TRANSFORMATION).filter(|m| m.len() >= 16)
        {
            GeoTransform {
                x0: m[3],
                dx: m[0],
                rx: m[1],
                y0: m[7],
                ry: m[4],
                dy: m[5],
            }
        } else {
            let scale = doubles(tags::MODEL_PIXEL_SCALE).filter(|s| s.len() >= 2)?;
            let tie = doubles(tags::MODEL_TIEPOINT).filter(|t| t.len() >= 6)?;
            let (dx, dy) = (scale[0], -scale[1]);
            GeoTransform {
                x0: tie[3] - tie[0] * dx,
                dx,
                rx: 0.0,
                y0: tie[4] - tie[1] * dy,
                ry: 0.0,
                dy,
            }
        };
        if raster_type(meta) == Some(2) {
            gt.x0 -= 0.5 * (gt.dx + gt.rx);
            gt.y0 -= 0.5 * (gt.ry + gt.dy);
        }
        Some(gt)
    }

    /// GeoTIFF tags (pixel scale and tiepoint, PixelIsArea) for this transform, with no
    /// CRS: for rasters made from coordinates alone.
    pub fn to_plain_tags(self) -> Vec<GeoTag> {
        self.to_tags(&[], false)
    }

    /// Cell coordinates (column, row; `(0, 0)` the centre of the top-left cell) of the
    /// map point `(x, y)` on a north-up grid.
    pub fn to_cell(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.x0) / self.dx - 0.5, (y - self.y0) / self.dy - 0.5)
    }

    /// True when the grid is north-up (no rotation terms).
    pub fn is_north_up(&self) -> bool {
        self.rx == 0.0 && self.ry == 0.0
    }

    /// GeoTIFF tags for this transform and, when `geo_keys` (id, value) are given, a
    /// GeoKeyDirectory with those and the raster type: PixelIsPoint (tiepoint at the
    /// centre of the top-left cell, as GDAL writes SRTM) when `point`, else PixelIsArea.
    /// Without keys no directory is written: the CRS is unknown, and a directory without
    /// one would make GDAL invent a local CRS.
    pub(crate) fn to_tags(self, geo_keys: &[(u16, u16)], point: bool) -> Vec<GeoTag> {
        let (tx, ty) = if point && !geo_keys.is_empty() {
            (
                self.x0 + 0.5 * (self.dx + self.rx),
                self.y0 + 0.5 * (self.ry + self.dy),
            )
        } else {
            (self.x0, self.y0)
        };
        let mut out = vec![
            GeoTag {
                code: tags::MODEL_PIXEL_SCALE,
                value: TagValue::Doubles(vec![self.dx, -self.dy, 0.0]),
            },
            GeoTag {
                code: tags::MODEL_TIEPOINT,
                value: TagValue::Doubles(vec![0.0, 0.0, 0.0, tx, ty, 0.0]),
            },
        ];
        if !geo_keys.is_empty() {
            let mut keys: Vec<(u16, u16)> = vec![(GT_RASTER_TYPE, if point { 2 } else { 1 })];
            keys.extend_from_slice(geo_keys);
            keys.sort_unstable();
            let mut dir = vec![1, 1, 0, keys.len() as u16];
            for (id, v) in keys {
                dir.extend_from_slice(&[id, 0, 1, v]);
            }
            out.push(GeoTag {
                code: tags::GEO_KEY_DIRECTORY,
                value: TagValue::Shorts(dir),
            });
        }
        out
    }
}

/// Geographic WGS 84 (EPSG:4326) keys.
pub(crate) const WGS84_KEYS: [(u16, u16); 2] = [(GT_MODEL_TYPE, 2), (GEOGRAPHIC_TYPE, 4326)];

/// The keys of the geographic CRS EPSG:`code`.
pub(crate) fn geographic_keys(code: u16) -> [(u16, u16); 2] {
    [(GT_MODEL_TYPE, 2), (GEOGRAPHIC_TYPE, code)]
}

/// The keys of the projected CRS EPSG:`code`.
pub(crate) fn projected_keys(code: u16) -> [(u16, u16); 2] {
    [(GT_MODEL_TYPE, 1), (PROJECTED_CS_TYPE, code)]
}

/// A datum of the readers' headers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Datum {
    Wgs84,
    Wgs72,
    Nad83,
    Nad27,
}

impl Datum {
    /// The EPSG code of its geographic CRS.
    pub(crate) fn geographic(self) -> u16 {
        match self {
            Datum::Wgs84 => 4326,
            Datum::Wgs72 => 4322,
            Datum::Nad83 => 4269,
            Datum::Nad27 => 4267,
        }
    }

    /// The EPSG code of its UTM zone `zone` (north or south), where EPSG defines one.
    pub(crate) fn utm(self, zone: u32, north: bool) -> Option<u16> {
        if !(1..=60).contains(&zone) {
            return None;
        }
        let z = zone as u16;
        match (self, north) {
            (Datum::Wgs84, true) => Some(32600 + z),
            (Datum::Wgs84, false) => Some(32700 + z),
            (Datum::Wgs72, true) => Some(32200 + z),
            (Datum::Wgs72, false) => Some(32300 + z),
            (Datum::Nad83, true) if (1..=23).contains(&z) => Some(26900 + z),
            (Datum::Nad27, true) if (3..=22).contains(&z) => Some(26700 + z),
            _ => None,
        }
    }
}

/// True when the raster's GeoKeys say PixelIsPoint (GTRasterTypeGeoKey 2: values
/// stand at the cells' centres, GDAL's `AREA_OR_POINT=Point`, as SRTM is written); false
/// for PixelIsArea or no key. [`GeoTransform::from_meta`] has already moved such a
/// raster's transform to the cells' corners.
///
/// ```
/// use odetlap::{GeoTag, RasterMeta, SampleType, TagValue};
///
/// let mut meta = RasterMeta::new(SampleType::I16);
/// assert!(!odetlap_raster::pixel_is_point(&meta));
/// meta.georef.push(GeoTag { code: 34735, value: TagValue::Shorts(vec![1, 1, 0, 1, 1025, 0, 1, 2]) });
/// assert!(odetlap_raster::pixel_is_point(&meta));
/// ```
pub fn pixel_is_point(meta: &RasterMeta) -> bool {
    raster_type(meta) == Some(2)
}

/// The GTRasterTypeGeoKey value (1 = PixelIsArea, 2 = PixelIsPoint), if present.
fn raster_type(meta: &RasterMeta) -> Option<u16> {
    geo_key(meta, GT_RASTER_TYPE)
}

/// A short GeoKey stored in the directory itself, if present.
fn geo_key(meta: &RasterMeta, id: u16) -> Option<u16> {
    let Some(TagValue::Shorts(dir)) = meta.tag(tags::GEO_KEY_DIRECTORY) else {
        return None;
    };
    dir.get(4..)?
        .chunks_exact(4)
        .find(|k| k[0] == id && k[1] == 0)
        .map(|k| k[3])
}

/// GeoKey ProjectedCSTypeGeoKey.
const PROJECTED_CS_TYPE: u16 = 3072;
/// GeoKey ProjLinearUnitsGeoKey.
const PROJ_LINEAR_UNITS: u16 = 3076;

/// Where the ground spacing of [`ground_spacing`] came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpacingSource {
    /// A projected CRS; its linear unit, in metres.
    Projected {
        /// Metres per unit of the CRS.
        unit_metres: f64,
    },
    /// A geographic CRS: degrees converted to metres on the WGS 84 ellipsoid, row by row.
    Geographic,
    /// No CRS in the file, but a cell size and extent that only make sense in degrees of
    /// a geographic grid (cell < 0.1, the extent within ±180, ±90): read as degrees.
    AssumedGeographic,
    /// No CRS in the file: the cell size is taken to be in metres.
    AssumedMetres,
}

impl SpacingSource {
    /// A phrase for messages.
    pub fn describe(self) -> String {
        match self {
            SpacingSource::Projected { unit_metres: 1.0 } => "projected CRS, metres".into(),
            SpacingSource::Projected { unit_metres } => {
                format!("projected CRS, unit {unit_metres} m")
            }
            SpacingSource::Geographic => "geographic CRS, degrees converted to metres".into(),
            SpacingSource::AssumedGeographic => {
                "no CRS; cell size read as degrees (it fits only a geographic grid)".into()
            }
            SpacingSource::AssumedMetres => "no CRS; cell size read as metres".into(),
        }
    }
}

/// Metres per degree of latitude and of longitude at latitude `lat` (degrees), on the
/// WGS 84 ellipsoid (series for the meridian and parallel arc lengths).
pub fn metres_per_degree(lat: f64) -> (f64, f64) {
    let p = lat.to_radians();
    let lat_m =
        111_132.92 - 559.82 * (2.0 * p).cos() + 1.175 * (4.0 * p).cos() - 0.0023 * (6.0 * p).cos();
    let lon_m = 111_412.84 * p.cos() - 93.5 * (3.0 * p).cos() + 0.118 * (5.0 * p).cos();
    (lat_m, lon_m)
}

/// The ground distance between cell centres of a north-up raster, for slopes and
/// hillshades, and how it was found; `None` without a geotransform or when the grid is
/// rotated.
pub fn ground_spacing(
    meta: &RasterMeta,
    rows: usize,
) -> Option<(odetlap::terrain::Spacing, SpacingSource)> {
    let gt = GeoTransform::from_meta(meta)?;
    if !gt.is_north_up() || gt.dx == 0.0 || gt.dy == 0.0 {
        return None;
    }
    let model = geo_key(meta, GT_MODEL_TYPE);
    let geographic =
        model == Some(2) || (model.is_none() && geo_key(meta, GEOGRAPHIC_TYPE).is_some());
    let projected =
        model == Some(1) || (model.is_none() && geo_key(meta, PROJECTED_CS_TYPE).is_some());
    let source = if geographic {
        SpacingSource::Geographic
    } else if projected {
        let unit_metres = match geo_key(meta, PROJ_LINEAR_UNITS) {
            Some(9002) => 0.3048,
            Some(9003) => 1200.0 / 3937.0,
            _ => 1.0,
        };
        SpacingSource::Projected { unit_metres }
    } else {
        let y_end = gt.y0 + gt.dy * rows as f64;
        let fits = gt.dx.abs() < 0.1
            && gt.dy.abs() < 0.1
            && gt.x0.abs() <= 360.0
            && gt.y0.abs() <= 90.0
            && y_end.abs() <= 90.0;
        if fits {
            SpacingSource::AssumedGeographic
        } else {
            SpacingSource::AssumedMetres
        }
    };
    let spacing = match source {
        SpacingSource::Projected { unit_metres } => odetlap::terrain::Spacing::uniform(
            rows,
            gt.dx.abs() * unit_metres,
            gt.dy.abs() * unit_metres,
        ),
        SpacingSource::AssumedMetres => {
            odetlap::terrain::Spacing::uniform(rows, gt.dx.abs(), gt.dy.abs())
        }
        SpacingSource::Geographic | SpacingSource::AssumedGeographic => {
            let mid = gt.y0 + gt.dy * rows as f64 / 2.0;
            let dy = gt.dy.abs() * metres_per_degree(mid).0;
            let dx = (0..rows)
                .map(|r| {
                    let lat = gt.y0 + gt.dy * (r as f64 + 0.5);
                    gt.dx.abs() * metres_per_degree(lat).1
                })
                .collect();
            odetlap::terrain::Spacing { dx, dy }
        }
    };
    Some((spacing, source))
}

/// The EPSG code of the raster's CRS, as its GeoKeys name it: the projected CRS
/// (ProjectedCSTypeGeoKey) of a projected raster, the geographic one
/// (GeographicTypeGeoKey) of a geographic raster; `None` when the keys name none or a
/// user-defined one (32767).
///
/// ```
/// use odetlap::{GeoTag, RasterMeta, SampleType, TagValue};
/// use odetlap_raster::epsg;
///
/// let mut meta = RasterMeta::new(SampleType::I16);
/// assert_eq!(epsg(&meta), None);
/// // GTModelTypeGeoKey 1 (projected), ProjectedCSTypeGeoKey 32611 (UTM 11 N).
/// meta.georef.push(GeoTag { code: 34735, value: TagValue::Shorts(vec![1, 1, 0, 2, 1024, 0, 1, 1, 3072, 0, 1, 32611]) });
/// assert_eq!(epsg(&meta), Some(32611));
/// ```
pub fn epsg(meta: &RasterMeta) -> Option<u16> {
    let model = geo_key(meta, GT_MODEL_TYPE);
    let code = match model {
        Some(1) => geo_key(meta, PROJECTED_CS_TYPE),
        Some(2) => geo_key(meta, GEOGRAPHIC_TYPE),
        _ => geo_key(meta, PROJECTED_CS_TYPE).or_else(|| geo_key(meta, GEOGRAPHIC_TYPE)),
    }?;
    (code != 0 && code != 32767).then_some(code)
}

/// The georeferencing tags of `meta` for the window of the raster whose top-left cell is
/// `(row, col)`: the tiepoint or transformation moved to that cell, every other tag kept.
pub fn shift_georef(meta: &RasterMeta, row: usize, col: usize) -> Vec<GeoTag> {
    let (r, c) = (row as f64, col as f64);
    let scale = match meta.tag(tags::MODEL_PIXEL_SCALE) {
        Some(TagValue::Doubles(s)) if s.len() >= 2 => Some((s[0], s[1])),
        _ => None,
    };
    meta.georef
        .iter()
        .map(|t| {
            let value = match (&t.value, t.code) {
                (TagValue::Doubles(m), tags::MODEL_TRANSFORMATION) if m.len() >= 16 => {
                    let mut m = m.clone();
                    m[3] += m[0] * c + m[1] * r;
                    m[7] += m[4] * c + m[5] * r;
                    TagValue::Doubles(m)
                }
                (TagValue::Doubles(tp), tags::MODEL_TIEPOINT) if tp.len() >= 6 => match scale {
                    Some((sx, sy)) => {
                        let mut tp = tp.clone();
                        tp[3] += c * sx;
                        tp[4] -= r * sy;
                        TagValue::Doubles(tp)
                    }
                    None => t.value.clone(),
                },
                _ => t.value.clone(),
            };
            GeoTag {
                code: t.code,
                value,
            }
        })
        .collect()
}
