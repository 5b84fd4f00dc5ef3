//! The simple API: a grid and a target in, bytes out; bytes in, a grid out.
//!
//! [`compress`] runs the lattice method for the target with its default settings;
//! [`compress_with`](crate::compress_with) and
//! [`decompress_with`](crate::decompress_with) are the detailed API behind it.

use crate::config::CompressConfig;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::{RasterMeta, SampleType};

/// What [`compress`] aims for.
///
/// ```
/// use odetlap::{compress, Config, Grid, Target};
///
/// let grid = Grid::from_fn(64, 64, |r, c| ((r * 5 + c * 3) % 50) as f64);
/// let bound = compress(&grid, &Config::new(Target::MaxError(2.0))?)?;
/// let budget = compress(&grid, &Config::new(Target::Bytes(400))?)?;
/// assert!(budget.len() <= 400);
/// assert!(Config::new(Target::MaxError(-1.0)).is_err());
/// # let _ = bound;
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Target {
    /// Every valid cell within this error of the original, in grid units (a correction
    /// layer makes sure; the file is decoded and checked before it is returned).
    MaxError(f64),
    /// Every valid cell within this fraction of the grid's elevation range (max − min
    /// over the valid cells): [`Target::MaxError`] scaled to the grid.
    MaxErrorOfRange(f64),
    /// A file of at most this many bytes, of the smallest error that fits.
    Bytes(usize),
    /// The smallest file whose RMS error is at most this (grid units). The lattice
    /// method: on a 1201x1201 SRTM tile within RMS 20 m, 6,103 bytes against the paper's
    /// loop's 48,504.
    Rms(f64),
    /// Research (the `research` feature): the paper's loop until the RMS error is at
    /// most this fraction of the first approximation's.
    #[cfg(feature = "research")]
    RelativeRms(f64),
    /// Research (the `research` feature): the paper's loop until this many points are
    /// stored.
    #[cfg(feature = "research")]
    Points(usize),
}

impl Target {
    /// The default target: every valid cell within 1% of the elevation range
    /// ([`Config::DEFAULT_RANGE_FRACTION`]).
    pub const DEFAULT: Target = Target::MaxErrorOfRange(Config::DEFAULT_RANGE_FRACTION);
}

/// Settings of [`compress`]: built by [`Config::new`] and the `with_*` setters, which
/// refuse targets and nodata values out of range, so every `Config` is valid.
///
/// ```
/// use odetlap::{Config, SampleType, Target};
///
/// let c = Config::new(Target::MaxError(0.5))?
///     .with_sample_type(SampleType::I16)?
///     .with_nodata(Some(-32768.0))?;
/// assert_eq!((c.target(), c.nodata()), (Target::MaxError(0.5), Some(-32768.0)));
/// assert!(Config::default().with_sample_type(SampleType::U16)?.with_nodata(Some(-1.0)).is_err());
/// assert_eq!(Config::default().target(), Target::DEFAULT);
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Config {
    target: Target,
    sample_type: SampleType,
    nodata: Option<f64>,
    effort: u8,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            target: Target::DEFAULT,
            sample_type: SampleType::F64,
            nodata: None,
            effort: CompressConfig::DEFAULT_EFFORT,
        }
    }
}

impl Config {
    /// The fraction of the elevation range of [`Target::DEFAULT`]: 1%. Measured on the
    /// shared DEMs (see README): compression ratios of 25:1 (a rugged 400x400 tile) to
    /// 170:1 (the float LIDAR DEM) against 2 bytes a cell, 65:1 on an SRTM 1201² tile.
    pub const DEFAULT_RANGE_FRACTION: f64 = 0.01;

    /// The default settings with `target`.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a target out of range: an error, a fraction or an RMS
    /// that is not finite and >= 0, a relative RMS that is not finite and > 0, 0 bytes or
    /// 0 points.
    pub fn new(target: Target) -> Result<Self> {
        let c = Self {
            target,
            ..Self::default()
        };
        c.detailed_with(None)?;
        Ok(c)
    }

    /// What to aim for. Default: [`Target::DEFAULT`].
    pub fn target(&self) -> Target {
        self.target
    }
    /// The sample type the grid's values come from: integer types are decoded to
    /// integers (and their error measured so). Default: [`SampleType::F64`].
    pub fn sample_type(&self) -> SampleType {
        self.sample_type
    }
    /// The raster's nodata value, kept in the file. Default: none.
    pub fn nodata(&self) -> Option<f64> {
        self.nodata
    }

    /// How hard the search tries, 1 (fastest) to 9 (smallest files): see
    /// [`CompressConfig::effort`]. Default: [`CompressConfig::DEFAULT_EFFORT`].
    pub fn effort(&self) -> u8 {
        self.effort
    }

    /// Sets the effort level.
    ///
    /// ```
    /// use odetlap::{compress, decompress, Config, Grid, Target};
    ///
    /// let grid = Grid::from_fn(64, 64, |r, c| ((r * 5 + c * 3) % 50) as f64);
    /// let fast = Config::new(Target::MaxError(2.0))?.with_effort(1)?;
    /// let back = decompress(&compress(&grid, &fast)?)?;
    /// assert!(grid.values().iter().zip(back.values()).all(|(a, b)| (a - b).abs() <= 2.0));
    /// assert!(Config::default().with_effort(0).is_err());
    /// # Ok::<(), odetlap::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `level` is from [`CompressConfig::MIN_EFFORT`] to
    /// [`CompressConfig::MAX_EFFORT`].
    pub fn with_effort(mut self, level: u8) -> Result<Self> {
        self.effort = level;
        self.detailed_with(None)?;
        Ok(self)
    }

    /// Sets the sample type.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] when the nodata value set is not representable in it.
    pub fn with_sample_type(mut self, sample_type: SampleType) -> Result<Self> {
        self.sample_type = sample_type;
        self.meta().validate()?;
        Ok(self)
    }

    /// Sets the nodata value.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] when it is not representable in the sample type (set the
    /// sample type first).
    pub fn with_nodata(mut self, nodata: Option<f64>) -> Result<Self> {
        self.nodata = nodata;
        self.meta().validate()?;
        Ok(self)
    }

    fn meta(&self) -> RasterMeta {
        RasterMeta {
            nodata: self.nodata,
            ..RasterMeta::new(self.sample_type)
        }
    }

    /// The detailed configuration this one stands for on `grid`: what [`compress`] hands
    /// to [`compress_with`](crate::compress_with), the default target resolved against
    /// the grid's range.
    ///
    /// ```
    /// use odetlap::{Config, Grid};
    ///
    /// let grid = Grid::from_fn(10, 10, |r, _| 100.0 + 50.0 * r as f64); // a 450 m range
    /// let detailed = Config::default().detailed(&grid)?;
    /// assert_eq!(detailed.max_error(), Some(4.5)); // 1% of it
    /// # Ok::<(), odetlap::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for [`Target::MaxErrorOfRange`] on a grid without valid
    /// cells.
    pub fn detailed(&self, grid: &Grid) -> Result<CompressConfig> {
        self.detailed_with(Some(grid))
    }

    /// [`Self::detailed`]; without a grid, a range of 1 stands for the grid's (the
    /// target's check in [`Self::new`]).
    fn detailed_with(&self, grid: Option<&Grid>) -> Result<CompressConfig> {
        let lattice = CompressConfig::lattice().with_effort(self.effort)?;
        Ok(match self.target {
            Target::MaxError(e) => lattice.with_max_error(e)?,
            Target::MaxErrorOfRange(f) => {
                if !(f.is_finite() && f >= 0.0) {
                    return Err(Error::config(format!(
                        "the error as a fraction of the range must be finite and >= 0 (was {f})"
                    )));
                }
                let range = match grid {
                    Some(g) => {
                        let (lo, hi) = g
                            .range()
                            .ok_or_else(|| Error::input("every cell is void (nodata)"))?;
                        hi - lo
                    }
                    None => 1.0,
                };
                lattice.with_max_error(f * range)?
            }
            Target::Bytes(n) => lattice.with_bytes(n)?,
            Target::Rms(m) => lattice.with_max_rms(m)?,
            #[cfg(feature = "research")]
            Target::RelativeRms(f) => CompressConfig::paper().with_rel_rms(f)?,
            #[cfg(feature = "research")]
            Target::Points(n) => CompressConfig::paper().with_points(n)?,
        })
    }
}

/// Compresses `grid` (NaN = void) to an `.odtl` file for `config`'s target.
///
/// ```
/// use odetlap::{compress, decompress, Config, Grid, Target};
///
/// let grid = Grid::from_fn(60, 80, |r, c| 300.0 + 40.0 * (r as f64 / 9.0).sin() * (c as f64 / 13.0).cos());
/// let bytes = compress(&grid, &Config::new(Target::MaxError(0.5)).unwrap()).unwrap();
/// let back = decompress(&bytes).unwrap();
/// assert!(grid.values().iter().zip(back.values()).all(|(a, b)| (a - b).abs() <= 0.5));
/// ```
///
/// # Errors
/// [`Error::InvalidConfig`] for targets out of range, [`Error::InvalidInput`] for grids
/// without valid cells or with infinite values, and what the detailed API gives.
pub fn compress(grid: &Grid, config: &Config) -> Result<Vec<u8>> {
    let meta = config.meta();
    let detailed = config.detailed(grid)?;
    #[cfg(feature = "research")]
    if !matches!(detailed.method(), crate::Method::Lattice(_)) {
        return Ok(crate::research::compress(grid, &meta, &detailed, &mut |_| {})?.bytes);
    }
    Ok(crate::compress::compress(grid, &meta, &detailed)?.bytes)
}

/// Decodes an `.odtl` file to its grid, every value as the original's sample type holds
/// it (integers for integer rasters), voids NaN; with the default
/// [`DecodeLimits`](crate::DecodeLimits).
///
/// ```
/// use odetlap::{compress, decompress, Config, Grid, SampleType, Target};
///
/// let grid = Grid::from_fn(40, 50, |r, c| if r == 3 && c == 4 { f64::NAN } else { (r * c) as f64 });
/// let config = Config::new(Target::MaxError(2.0))?.with_sample_type(SampleType::I16)?;
/// let back = decompress(&compress(&grid, &config)?)?;
/// assert!(back.get(3, 4).is_nan()); // the void comes back
/// assert!(back.values().iter().all(|v| v.is_nan() || v.fract() == 0.0)); // int16 values
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// # Errors
/// What [`decompress_with`](crate::decompress_with) gives for damaged or hostile files.
pub fn decompress(bytes: &[u8]) -> Result<Grid> {
    let d = crate::decompress::decompress(bytes, &crate::codec::DecodeLimits::default())?;
    Ok(crate::decompress::represented(d.grid, d.meta.sample_type))
}
