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

/// The GTRasterTypeGeoKey value (1 = PixelIsArea, 2 = PixelIsPoint), if present.
fn raster_type(meta: &RasterMeta) -> Option<u16> {
    let Some(TagValue::Shorts(dir)) = meta.tag(tags::GEO_KEY_DIRECTORY) else {
        return None;
    };
    dir.get(4..)?
        .chunks_exact(4)
        .find(|k| k[0] == GT_RASTER_TYPE && k[1] == 0)
        .map(|k| k[3])
}
