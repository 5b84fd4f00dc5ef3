//! What a file holds, as its header says: the format version, the method, the layers,
//! the grid.

use crate::meta::SampleType;

/// What a file holds, from its header.
///
/// ```
/// use odetlap::{compress, read_header, Config, DecodeLimits, Grid, StoredMethod, Target};
///
/// let grid = Grid::from_fn(30, 20, |r, c| (r * c) as f64);
/// let file = compress(&grid, &Config::new(Target::MaxError(1.0))?)?;
/// let h = read_header(&file, &DecodeLimits::default())?;
/// assert_eq!((h.format, h.method, h.rows, h.cols), ((1, 0), StoredMethod::Lattice, 30, 20));
/// assert!(!h.layers.detail); // a detail layer only under a byte budget or an RMS target
/// assert_eq!(h.method.name(), "lattice");
/// assert!(h.layers.names().contains(&"curvature"));
/// # Ok::<(), odetlap::Error>(())
/// ```
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// The format version, `(major, minor)`: `(1, 0)` for a file of this release's
    /// format; `(0, v)` for a research container of version `v` (the paper's and the
    /// fitted method's points).
    pub format: (u8, u8),
    /// The features the file needs a decoder to know (bits; none are defined in 1.0).
    pub required: u64,
    /// The method that wrote it.
    pub method: StoredMethod,
    /// The layers its tiles hold.
    pub layers: Layers,
    /// Grid rows.
    pub rows: usize,
    /// Grid columns.
    pub cols: usize,
    /// Smoothness weight R the decoder solves with.
    pub r: f64,
    /// Sample type of the original raster.
    pub sample_type: SampleType,
    /// Nodata value of the original raster.
    pub nodata: Option<f64>,
    /// Stored points: the lattice nodes over all tiles (0 from [`crate::read_header`],
    /// which reads no tile).
    pub points: usize,
}

/// The method a file was written by (an example at [`Header`]).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoredMethod {
    /// The lattice method (format 1).
    Lattice,
    /// The paper's points (a research container).
    Paper,
    /// The fitted method (a research container).
    Fitted,
}

impl StoredMethod {
    /// Its name: `lattice`, `paper` or `fitted`.
    pub fn name(self) -> &'static str {
        match self {
            StoredMethod::Lattice => "lattice",
            StoredMethod::Paper => "paper",
            StoredMethod::Fitted => "fitted",
        }
    }
}

/// The layers a format-1 file's tiles hold beside their lattices, as its header says.
///
/// ```
/// use odetlap::Layers;
///
/// let mut layers = Layers::default();
/// layers.correction = true;
/// layers.curvature = true;
/// assert_eq!(layers.names(), ["correction", "curvature"]); // what `odetlap info` lists
/// ```
#[non_exhaustive]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Layers {
    /// Some tile has a detail layer (wavelet coefficients of what the lattice misses).
    pub detail: bool,
    /// Some tile has a correction layer (a multiple of a step per cell: the bound).
    pub correction: bool,
    /// Some correction layer predicts its offsets from its decoded neighbours'.
    pub predicted: bool,
    /// The file has a curvature limit the decoder applies to each tile.
    pub curvature: bool,
}

impl Layers {
    /// The names of the layers it holds: `detail`, `correction`, `predicted`,
    /// `curvature`, in that order.
    pub fn names(&self) -> Vec<&'static str> {
        [
            (self.detail, "detail"),
            (self.correction, "correction"),
            (self.predicted, "predicted"),
            (self.curvature, "curvature"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
    }
}
