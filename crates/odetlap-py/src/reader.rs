//! `odetlap.Reader`: a file opened once, whose windows and overview levels decode from
//! the tiles they reach (the library's `Reader`), for the xarray backend and for callers
//! who read a large file piece by piece.

use crate::{decode_error, numpy_name, on_threads, set_figures, write_decoded};
use odetlap::{DecodeLimits, Rect};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

/// Reader(data, max_cells=None, cache_bytes=None)
/// --
///
/// odetlap bytes opened for reading windows: the header, georeferencing and tile
/// directory are read once; `read` then decodes only the tiles a window reaches and
/// keeps them in a cache (`cache_bytes` of decoded tiles, default 256 MiB; 0: none).
/// A window's values are those of the same cells of `decompress(data)`. Reads may run
/// from several threads at once (the GIL is released while tiles are decoded).
///
/// `max_cells`: the largest grid to accept, as for `decompress`.
///
/// Raises odetlap.DecodeError for data that is not a stream this release reads.
#[pyclass(frozen, module = "odetlap._odetlap")]
pub(crate) struct Reader {
    inner: odetlap::Reader,
    /// The bytes it was opened from, and how: what pickling sends to a worker.
    data: Py<PyBytes>,
    max_cells: Option<u64>,
    cache_bytes: Option<usize>,
}

/// `(row, col, rows, cols)` as the library's rectangle.
fn rect((r0, c0, rows, cols): (usize, usize, usize, usize)) -> Rect {
    Rect {
        r0,
        r1: r0.saturating_add(rows),
        c0,
        c1: c0.saturating_add(cols),
    }
}

#[pymethods]
impl Reader {
    #[new]
    #[pyo3(signature = (data, max_cells=None, cache_bytes=None))]
    fn new(
        py: Python<'_>,
        data: Bound<'_, PyBytes>,
        max_cells: Option<u64>,
        cache_bytes: Option<usize>,
    ) -> PyResult<Reader> {
        let mut limits = DecodeLimits::default();
        if let Some(n) = max_cells {
            limits = limits.with_max_cells(n);
        }
        let bytes = data.as_bytes();
        let mut inner = py
            .detach(|| odetlap::Reader::new(bytes, &limits))
            .map_err(decode_error)?;
        if let Some(n) = cache_bytes {
            inner = inner.with_cache_bytes(n);
        }
        Ok(Reader {
            inner,
            data: data.unbind(),
            max_cells,
            cache_bytes,
        })
    }

    /// Pickled as the bytes it reads and its options (a dask worker opens its own).
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Py<PyBytes>, Option<u64>, Option<usize>))> {
        let me = slf.get();
        let py = slf.py();
        Ok((
            slf.get_type().into_any(),
            (me.data.clone_ref(py), me.max_cells, me.cache_bytes),
        ))
    }

    /// (rows, cols) of the grid.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        let h = self.inner.header();
        (h.rows, h.cols)
    }

    /// The numpy dtype name of the cells ('int16', 'uint16', 'int32', 'float32',
    /// 'float64').
    #[getter]
    fn dtype(&self) -> &'static str {
        numpy_name(self.inner.header().sample_type)
    }

    /// The nodata value void cells take, or None (float grids then use NaN).
    #[getter]
    fn nodata(&self) -> Option<f64> {
        self.inner.header().nodata
    }

    /// The GDAL geotransform (x0, dx, rx, y0, ry, dy) at the corner of the top-left
    /// cell, as GDAL reads the source's tags (a PixelIsPoint raster's moved half a
    /// cell), or None for a grid without georeferencing.
    #[getter]
    fn geotransform(&self) -> Option<(f64, f64, f64, f64, f64, f64)> {
        odetlap_raster::GeoTransform::from_meta(self.inner.meta())
            .map(|g| (g.x0, g.dx, g.rx, g.y0, g.ry, g.dy))
    }

    /// The EPSG code of the CRS the GeoKeys name, or None (none, or user-defined).
    #[getter]
    fn epsg(&self) -> Option<u16> {
        odetlap_raster::epsg(self.inner.meta())
    }

    /// 'Point' when the source said its values stand at the cells' centres
    /// (PixelIsPoint, as SRTM), else 'Area': GDAL's AREA_OR_POINT.
    #[getter]
    fn area_or_point(&self) -> &'static str {
        if odetlap_raster::pixel_is_point(self.inner.meta()) {
            "Point"
        } else {
            "Area"
        }
    }

    /// A one-cell GeoTIFF carrying the georeferencing tags as the source had them
    /// (for rasterio or GDAL to read the CRS exactly as they read the source's), or
    /// None for a grid without georeferencing.
    fn georef_geotiff<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyBytes>>> {
        let tiff = odetlap_raster::georef_geotiff(self.inner.meta())
            .map_err(|e| PyValueError::new_err(format!("georeferencing GeoTIFF: {e}")))?;
        Ok(tiff.map(|t| PyBytes::new(py, &t)))
    }

    /// What the encoder wrote about the file: `method`, `format_version`, `encoder`
    /// ('odetlap X.Y.Z'), the bound asked (`max_error_asked`, `max_rms_asked`) and the
    /// errors it measured on every valid cell (`max_error`, `rms`); None where the file
    /// holds none (a file written under a byte budget holds no bound or errors).
    #[getter]
    fn figures<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let h = self.inner.header();
        let d = PyDict::new(py);
        d.set_item("method", h.method.name())?;
        d.set_item("format_version", format!("{}.{}", h.format.0, h.format.1))?;
        set_figures(&d, self.inner.metadata())?;
        Ok(d)
    }

    /// The tiles as (row, col, rows, cols), row-major: the grid's natural chunks.
    #[getter]
    fn tiles(&self) -> Vec<(usize, usize, usize, usize)> {
        (0..self.inner.tile_count())
            .map(|t| {
                let r = self.inner.tile(t);
                (r.r0, r.c0, r.rows(), r.cols())
            })
            .collect()
    }

    /// The tiles (indices into `tiles`) a window (row, col, rows, cols) reaches.
    fn tiles_meeting(&self, window: (usize, usize, usize, usize)) -> Vec<usize> {
        self.inner.tiles_meeting(rect(window))
    }

    /// How many tiles this reader has decoded so far (again after the cache dropped
    /// one counts again).
    #[getter]
    fn tiles_solved(&self) -> usize {
        self.inner.tiles_solved()
    }

    /// Overview levels: level k (1 to this) is the grid reduced 2**k times a side,
    /// down to the first at most 256 cells on its longer side.
    #[getter]
    fn overview_count(&self) -> usize {
        self.inner.overview_count()
    }

    /// (rows, cols) of overview level `level` (0: the grid).
    fn overview_size(&self, level: usize) -> (usize, usize) {
        self.inner.overview_size(level)
    }

    /// read(window=None, *, level=0, out=None, threads=None)
    /// --
    ///
    /// The cells of `window` (row, col, rows, cols; None: the whole grid or level) as
    /// a numpy array of the grid's dtype, voids as `decompress` gives them (NaN, or the
    /// nodata value). `level` > 0 reads overview level `level`, whose cells each stand
    /// for a 2**level square of the grid (the value at its centre, from the lattice and
    /// the detail layer's coarse levels: within what those leave of the terrain).
    /// `out`: an array of that dtype and shape to write into, returned.
    ///
    /// Raises ValueError for a window that is empty or leaves the grid or level, or a
    /// level past `overview_count`; odetlap.DecodeError for damaged tiles.
    #[pyo3(signature = (window=None, *, level=0, out=None, threads=None))]
    fn read<'py>(
        &self,
        py: Python<'py>,
        window: Option<(usize, usize, usize, usize)>,
        level: usize,
        out: Option<&Bound<'py, PyAny>>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (rows, cols) = self.inner.overview_size(level);
        let win = window.map_or(Rect::whole(rows, cols), rect);
        let grid = py.detach(|| {
            on_threads(threads, || {
                if level == 0 {
                    self.inner.read(win)
                } else {
                    self.inner.read_overview(level, win)
                }
            })
        })?;
        let grid = grid.map_err(decode_error)?;
        let shape = (grid.rows(), grid.cols());
        let meta = self.inner.meta();
        write_decoded(py, grid.into_values(), shape, meta, out)
    }

    fn __repr__(&self) -> String {
        let (rows, cols) = self.shape();
        format!(
            "odetlap.Reader({rows}x{cols} {}, {} tiles, {} overview levels)",
            self.dtype(),
            self.inner.tile_count(),
            self.inner.overview_count()
        )
    }
}
