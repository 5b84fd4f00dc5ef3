//! The `odetlap._odetlap` extension module: numpy arrays in and out of the odetlap
//! library, and `Reader` (windows of a file opened once). The Python package
//! (`python/odetlap`) re-exports them and adds the numcodecs and zarr codecs and the
//! xarray backend.
//!
//! Arguments are checked here and by the library's setters (a `ValueError` with the
//! library's message); damaged data raises `odetlap.DecodeError`. The GIL is released
//! while the library works.

use numpy::{Element, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use odetlap::{CompressConfig, Config, DecodeLimits, Error, Grid, RasterMeta, Rect, SampleType};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

mod reader;

create_exception!(
    _odetlap,
    DecodeError,
    PyValueError,
    "The data is not an odetlap stream this release decodes: damaged, cut short, of \
     another format version, or past the decoder's limits."
);

/// A library error as the Python exception it stands for.
fn compress_error(e: Error) -> PyErr {
    match e {
        Error::InvalidConfig(_) | Error::InvalidInput(_) => PyValueError::new_err(e.to_string()),
        // The encoder decodes its own file before returning it: a failure there is ours.
        e => PyRuntimeError::new_err(e.to_string()),
    }
}

pub(crate) fn decode_error(e: Error) -> PyErr {
    match e {
        Error::InvalidInput(_) | Error::InvalidConfig(_) => PyValueError::new_err(e.to_string()),
        // The cell limit is the caller's (`max_cells=`, which raises the memory limit
        // with it); the other limits' messages name their own fields.
        Error::LimitExceeded {
            limit: odetlap::Limit::Cells,
            ..
        } => DecodeError::new_err(format!("{e}; pass max_cells=N to decompress to raise it")),
        e => DecodeError::new_err(e.to_string()),
    }
}

/// `f` on a pool of `threads` threads (`None`: rayon's global pool, one a core).
pub(crate) fn on_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    match threads {
        None => Ok(f()),
        Some(0) => Err(PyValueError::new_err("threads must be >= 1 (was 0)")),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| PyRuntimeError::new_err(format!("thread pool: {e}")))?;
            Ok(pool.install(f))
        }
    }
}

/// The sample types numpy arrays bring, with their numpy names.
trait Sample: Element + Copy + Send + Sync {
    const TYPE: SampleType;
    fn to_f64(self) -> f64;
    fn from_f64(v: f64) -> Self;
}

macro_rules! sample {
    ($t:ty, $st:expr) => {
        impl Sample for $t {
            const TYPE: SampleType = $st;
            fn to_f64(self) -> f64 {
                self as f64
            }
            fn from_f64(v: f64) -> Self {
                v as $t
            }
        }
    };
}
sample!(i16, SampleType::I16);
sample!(u16, SampleType::U16);
sample!(i32, SampleType::I32);
sample!(f32, SampleType::F32);
sample!(f64, SampleType::F64);

/// The grid of `array` (voids NaN) and the nodata value the file keeps.
fn grid_of<T: Sample>(
    array: &Bound<'_, PyAny>,
    nodata: Option<f64>,
) -> PyResult<Option<(Grid, Option<f64>)>> {
    let Ok(a) = array.extract::<PyReadonlyArray2<'_, T>>() else {
        return Ok(None);
    };
    let (rows, cols) = (a.shape()[0], a.shape()[1]);
    let view = a.as_array();
    if let Some(nd) = nodata {
        if !(nd.is_nan() || T::TYPE.holds(nd)) {
            return Err(PyValueError::new_err(format!(
                "nodata {nd} is not a value of {}",
                T::TYPE.name()
            )));
        }
    }
    let mut nan = false;
    let mut values = Vec::with_capacity(rows * cols);
    for &v in view.iter() {
        let x = v.to_f64();
        if x.is_nan() {
            nan = true;
            values.push(f64::NAN);
        } else if nodata == Some(x) {
            values.push(f64::NAN);
        } else {
            values.push(x);
        }
    }
    let nodata = nodata.filter(|v| !v.is_nan());
    if let (true, Some(nd)) = (nan, nodata) {
        if view.iter().any(|v| v.to_f64() == nd) {
            // Both would come back as the one nodata value the file keeps.
            return Err(PyValueError::new_err(format!(
                "the array has NaN cells and cells of nodata {nd}: both are voids, and \
                 only one of them can come back; replace one by the other"
            )));
        }
    }
    let grid = Grid::new(rows, cols, values).map_err(compress_error)?;
    Ok(Some((grid, if nan { None } else { nodata })))
}

/// The grid, the sample type and the nodata value of a 2-D numpy array.
fn read_array(
    array: &Bound<'_, PyAny>,
    nodata: Option<f64>,
) -> PyResult<(Grid, SampleType, Option<f64>)> {
    macro_rules! try_type {
        ($t:ty) => {
            if let Some((g, nd)) = grid_of::<$t>(array, nodata)? {
                return Ok((g, <$t as Sample>::TYPE, nd));
            }
        };
    }
    try_type!(i16);
    try_type!(u16);
    try_type!(i32);
    try_type!(f32);
    try_type!(f64);
    let what = match array.getattr("dtype") {
        Ok(d) => format!("an array of {d} with {} dimensions", array.getattr("ndim")?),
        Err(_) => format!("a {}", array.get_type().name()?),
    };
    Err(PyTypeError::new_err(format!(
        "expected a 2-D numpy array of int16, uint16, int32, float32 or float64, got {what}"
    )))
}

/// The library configuration the keyword arguments ask for on `grid`.
fn config_for(
    grid: &Grid,
    max_error: Option<f64>,
    bytes: Option<usize>,
    max_rms: Option<f64>,
    method: Option<&str>,
) -> odetlap::Result<CompressConfig> {
    let targets = max_error.is_some() || bytes.is_some() || max_rms.is_some();
    let base = match method {
        None if !targets => return Config::default().detailed(grid),
        None | Some("lattice") => CompressConfig::lattice(),
        Some(other) => {
            return Err(Error::InvalidConfig(format!(
                "method must be 'lattice' (was {other:?}; the paper's and the fitted method \
                 are research, in the Rust crate's `research` feature)"
            )))
        }
    };
    let mut c = base;
    if let Some(e) = max_error {
        c = c.with_max_error(e)?;
    }
    if let Some(n) = bytes {
        c = c.with_bytes(n)?;
    }
    if let Some(m) = max_rms {
        c = c.with_max_rms(m)?;
    }
    Ok(c)
}

/// compress(array, *, max_error=None, bytes=None, max_rms=None, method=None, nodata=None, threads=None, tags=None, effort=None)
/// --
///
/// Compresses a 2-D numpy array (int16, uint16, int32, float32 or float64) to odetlap
/// bytes. NaN cells (floats) and cells equal to `nodata` are voids and come back as
/// they went in.
///
/// With no target: every valid cell within 1% of the elevation range (the lattice
/// method). `max_error`: every valid cell within it (checked by decoding before the
/// bytes are returned); `bytes`: at most this many bytes, of the smallest error that
/// fits (with `max_error`: the smallest RMS within that bound); `max_rms`: the smallest
/// stream of at most that RMS error. `method`: 'lattice' (the default and only one: the
/// `.odtl` format 1). `threads`: worker threads (default: one a core); the bytes are the
/// same for any count. `tags`: a dict of str to str kept in the stream's metadata
/// (`info(data)["tags"]`; under `bytes` they count against the budget). `effort`: how
/// hard the search tries within an error bound, 1 (fastest) to 9 (smallest streams;
/// default 3); every level meets the bound, and decoding does not depend on it.
///
/// Raises ValueError for arguments out of range, TypeError for arrays of another kind.
#[pyfunction]
#[pyo3(signature = (array, *, max_error=None, bytes=None, max_rms=None, method=None, nodata=None, threads=None, tags=None, effort=None))]
#[allow(clippy::too_many_arguments)]
fn compress<'py>(
    py: Python<'py>,
    array: &Bound<'py, PyAny>,
    max_error: Option<f64>,
    bytes: Option<usize>,
    max_rms: Option<f64>,
    method: Option<&str>,
    nodata: Option<f64>,
    threads: Option<usize>,
    tags: Option<&Bound<'py, PyDict>>,
    effort: Option<u8>,
) -> PyResult<Bound<'py, PyBytes>> {
    let (grid, sample_type, nodata) = read_array(array, nodata)?;
    let mut config =
        config_for(&grid, max_error, bytes, max_rms, method).map_err(compress_error)?;
    if let Some(e) = effort {
        config = config.with_effort(e).map_err(compress_error)?;
    }
    for (k, v) in tags.map(|d| d.iter()).into_iter().flatten() {
        let (k, v): (String, String) = (k.extract()?, v.extract()?);
        config = config.with_tag(k, v).map_err(compress_error)?;
    }
    let meta = RasterMeta {
        nodata,
        ..RasterMeta::new(sample_type)
    };
    let out =
        py.detach(|| on_threads(threads, || odetlap::compress_with(&grid, &meta, &config)))?;
    let out = out.map_err(compress_error)?;
    Ok(PyBytes::new(py, &out.bytes))
}

/// Writes the decoded `values` (voids NaN) as `T` into `out`, or a new array.
fn write_out<'py, T: Sample>(
    py: Python<'py>,
    values: Vec<f64>,
    (rows, cols): (usize, usize),
    nodata: Option<f64>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let void = match nodata {
        Some(v) => v,
        None if T::TYPE.is_integer() && values.iter().any(|v| v.is_nan()) => {
            return Err(DecodeError::new_err(
                "an integer stream with voids but no nodata value",
            ))
        }
        None => f64::NAN,
    };
    let cast = |v: f64| T::from_f64(if v.is_nan() { void } else { v });
    match out {
        Some(o) => {
            let a = o.cast::<PyArray2<T>>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "out must be a 2-D numpy array of {} (the stream's type)",
                    T::TYPE.name()
                ))
            })?;
            if a.shape() != [rows, cols] {
                return Err(PyValueError::new_err(format!(
                    "out has shape {:?}, the data decodes to ({rows}, {cols})",
                    a.shape()
                )));
            }
            let mut rw = a
                .try_readwrite()
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            let slice = rw
                .as_slice_mut()
                .map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
            for (d, v) in slice.iter_mut().zip(values) {
                *d = cast(v);
            }
            Ok(o.clone())
        }
        None => {
            let data: Vec<T> = values.into_iter().map(cast).collect();
            Ok(PyArray1::from_vec(py, data)
                .reshape([rows, cols])?
                .into_any())
        }
    }
}

/// decompress(data, *, window=None, out=None, max_cells=None, shape=None, dtype=None, threads=None)
/// --
///
/// Decodes odetlap bytes to a numpy array of the original's dtype and shape, voids as
/// they went in (NaN, or the nodata value). `window=(row, col, rows, cols)` decodes
/// those cells only (the same values as the same cells of the whole). `out`: an array of
/// that dtype and shape to write into (C-contiguous), returned.
///
/// `max_cells`: the largest grid, in cells, to accept (default 2**26, 8192x8192); a
/// stream claiming more is refused before anything is allocated for it. `shape` and
/// `dtype`: the grid the caller expects (a zarr chunk's); a stream whose header says
/// otherwise is refused before it is decoded, and the cell limit is then the shape's.
/// `threads`: worker threads (default: one a core); the values do not depend on it.
///
/// Raises odetlap.DecodeError for data that is not a stream this release decodes, or
/// past the limits, ValueError for a window outside the grid.
#[pyfunction]
#[pyo3(signature = (data, *, window=None, out=None, max_cells=None, shape=None, dtype=None, threads=None))]
#[allow(clippy::too_many_arguments)]
fn decompress<'py>(
    py: Python<'py>,
    data: &[u8],
    window: Option<(usize, usize, usize, usize)>,
    out: Option<&Bound<'py, PyAny>>,
    max_cells: Option<u64>,
    shape: Option<(usize, usize)>,
    dtype: Option<&str>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut limits = DecodeLimits::default();
    if let Some(n) = max_cells {
        limits = limits.with_max_cells(n);
    }
    if shape.is_some() || dtype.is_some() {
        let h = odetlap::read_header(data, &limits).map_err(decode_error)?;
        if let Some((rows, cols)) = shape {
            if (h.rows, h.cols) != (rows, cols) {
                return Err(DecodeError::new_err(format!(
                    "the stream holds a {}x{} grid where {rows}x{cols} is expected",
                    h.rows, h.cols
                )));
            }
            limits.max_cells = limits.max_cells.min(rows as u64 * cols as u64);
        }
        if let Some(want) = dtype {
            let found = numpy_name(h.sample_type);
            if found != want {
                return Err(DecodeError::new_err(format!(
                    "the stream holds {found} where {want} is expected"
                )));
            }
        }
    }
    let decoded = py.detach(|| {
        on_threads(threads, || match window {
            None => odetlap::decompress_with(data, &limits),
            Some((r0, c0, rows, cols)) => {
                let rect = Rect {
                    r0,
                    r1: r0.saturating_add(rows),
                    c0,
                    c1: c0.saturating_add(cols),
                };
                odetlap::decompress_window(data, &limits, rect)
            }
        })
    })?;
    let d = decoded.map_err(decode_error)?;
    let shape = (d.grid.rows(), d.grid.cols());
    // As the raster's type holds them, in the decoded grid's own memory (no copy).
    let mut values = d.grid.into_values();
    d.meta.sample_type.represent_all(&mut values);
    write_decoded(py, values, shape, &d.meta, out)
}

/// Decoded `values` (voids NaN, each as `meta`'s sample type holds it) as a numpy array
/// of that type, voids `meta`'s nodata value, written into `out` or a new array.
pub(crate) fn write_decoded<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    shape: (usize, usize),
    meta: &RasterMeta,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let nodata = meta.nodata;
    match meta.sample_type {
        SampleType::I16 => write_out::<i16>(py, values, shape, nodata, out),
        SampleType::U16 => write_out::<u16>(py, values, shape, nodata, out),
        SampleType::I32 => write_out::<i32>(py, values, shape, nodata, out),
        SampleType::F32 => write_out::<f32>(py, values, shape, nodata, out),
        _ => write_out::<f64>(py, values, shape, nodata, out),
    }
}

/// info(data)
/// --
///
/// What odetlap bytes hold, without decoding them: shape, dtype, nodata, method,
/// `format_version` ('1.0'), `layers` (the tiles' layers beside their lattices), points
/// (lattice nodes), total bytes and bytes per section, the tiles (count, core size,
/// margin) and the lattices (row and column spacing and value step, per tile), the
/// encoder ('odetlap X.Y.Z'), the `effort` level it searched at (None when every
/// setting was given), and the errors asked and measured: `max_error_asked` and
/// `max_rms_asked` (what compress was given) and `max_error` and `rms` (what the encoder
/// measured on every valid cell of the decoded array, as float32, the largest error
/// rounded up). A stream written under a byte budget holds none of them (its size is
/// what was asked): those four are None.
///
/// Raises odetlap.DecodeError for data that is not a stream this release reads.
#[pyfunction]
fn info<'py>(py: Python<'py>, data: &[u8]) -> PyResult<Bound<'py, PyDict>> {
    let i = odetlap::inspect(data).map_err(decode_error)?;
    let h = &i.header;
    let d = PyDict::new(py);
    d.set_item("shape", (h.rows, h.cols))?;
    d.set_item("dtype", numpy_name(h.sample_type))?;
    d.set_item("nodata", h.nodata)?;
    d.set_item("method", h.method.name())?;
    d.set_item("format_version", format!("{}.{}", h.format.0, h.format.1))?;
    d.set_item("layers", h.layers.names())?;
    d.set_item("points", h.points)?;
    d.set_item("bytes", i.total_bytes)?;
    let sections = PyDict::new(py);
    for (tag, n) in &i.sections {
        let before: usize = match sections.get_item(tag)? {
            Some(v) => v.extract()?,
            None => 0,
        };
        sections.set_item(tag, before + n)?;
    }
    d.set_item("sections", sections)?;
    d.set_item("tiles", i.tiles.map(|(t, n)| (n, t.size(), t.margin())))?;
    d.set_item("lattice", i.lattice.clone())?;
    // The bound asked and the errors the encoder measured, when the stream holds them
    // (written under max_error or max_rms without a byte budget; None otherwise).
    let m = &i.metadata;
    set_figures(&d, m)?;
    let tags = PyDict::new(py);
    for (k, v) in &m.tags {
        tags.set_item(k, v)?;
    }
    d.set_item("tags", tags)?;
    Ok(d)
}

/// The encoder's release and the bound asked and errors measured of `m` into `d`
/// (None where the stream holds none).
pub(crate) fn set_figures(d: &Bound<'_, PyDict>, m: &odetlap::codec::Metadata) -> PyResult<()> {
    d.set_item(
        "encoder",
        m.encoder.map(|(a, b, c)| format!("odetlap {a}.{b}.{c}")),
    )?;
    d.set_item("effort", m.effort)?;
    d.set_item("max_error_asked", m.max_error_asked)?;
    d.set_item("max_rms_asked", m.max_rms_asked)?;
    d.set_item("max_error", m.max_error)?;
    d.set_item("rms", m.rms)?;
    Ok(())
}

pub(crate) fn numpy_name(t: SampleType) -> &'static str {
    match t {
        SampleType::I16 => "int16",
        SampleType::U16 => "uint16",
        SampleType::I32 => "int32",
        SampleType::F32 => "float32",
        _ => "float64",
    }
}

/// The extension module.
#[pymodule]
fn _odetlap(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(compress, m)?)?;
    m.add_function(wrap_pyfunction!(decompress, m)?)?;
    m.add_function(wrap_pyfunction!(info, m)?)?;
    m.add_class::<reader::Reader>()?;
    m.add("DecodeError", m.py().get_type::<DecodeError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
