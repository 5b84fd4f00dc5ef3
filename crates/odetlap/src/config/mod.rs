//! Compression settings with documented defaults. Every rule on them lives in one place,
//! the `validate()` of each type: the setters that take a value with a restricted range
//! run it and return `Result`, so a configuration out of range cannot be built (the
//! fields are read through getters), and the library runs it again before any work.

use crate::error::{Error, Result};
use crate::layout::Tiling;
use values::{check_value_step, positive};
#[cfg(feature = "research")]
pub(crate) mod research;
mod values;
#[cfg(feature = "research")]
use research::{FitParams, InitialSelection, LoopSolves, PointScheme};

/// How the points and their values are chosen and stored.
///
/// ```
/// use odetlap::{CompressConfig, LatticeParams, Method};
///
/// assert_eq!(CompressConfig::default().method(), Method::Lattice(LatticeParams::default()));
/// let fixed = Method::Lattice(LatticeParams::default().with_spacing(9)?);
/// assert_eq!(CompressConfig::lattice().with_method(fixed)?.method(), fixed);
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Method {
    /// A block-centred lattice whose values are fitted by least squares over every valid
    /// cell, solved and fitted exactly in the DCT domain (cost linear in the cells,
    /// whatever the number of points), quantised and range coded, with optional detail
    /// and correction layers: the `.odtl` format 1. Runs on any grid: in one piece, or in
    /// tiles without margins that each hold their own lattice and layers (see [`Tiles`]:
    /// by default grids over 1,024 cells a side).
    Lattice(LatticeParams),
    /// Research (the `research` feature): the paper's initial set and greedy refinement,
    /// the original elevations stored, point schemes and bzip2, in a research container.
    #[cfg(feature = "research")]
    Paper,
    /// Research (the `research` feature): a lattice plus extra points where the error
    /// stays large, values fitted by least squares over every valid cell, quantised and
    /// range coded, in a research container (grids up to 512 cells a side).
    #[cfg(feature = "research")]
    Fitted(FitParams),
}

/// Settings of [`Method::Lattice`]: fixed instead of searched.
///
/// ```
/// use odetlap::{compress_with, inspect, CompressConfig, Grid, LatticeParams, Method, RasterMeta, SampleType};
///
/// let grid = Grid::from_fn(40, 45, |r, c| (r * c % 23) as f64);
/// let params = LatticeParams::default().with_spacing(7)?.with_value_step(0.5)?;
/// let config = CompressConfig::lattice().with_method(Method::Lattice(params))?;
/// let file = compress_with(&grid, &RasterMeta::new(SampleType::F32), &config)?.bytes;
/// assert_eq!(inspect(&file)?.lattice, [(7, 7, 0.5)]);
/// assert!(LatticeParams::default().with_spacing(8).is_err()); // odd spacings only
/// assert_eq!((params.spacing(), params.value_step(), params.detail_step()), (Some(7), Some(0.5), None));
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub struct LatticeParams {
    pub(crate) spacing: Option<usize>,
    pub(crate) value_step: Option<f64>,
    pub(crate) detail_step: Option<f64>,
}

impl LatticeParams {
    /// Spacing when none is given and nothing is searched.
    pub const DEFAULT_SPACING: usize = 5;

    /// Cells between lattice nodes, odd, at least 1. Default: `None`: searched under an
    /// error bound or a byte budget, else [`LatticeParams::DEFAULT_SPACING`].
    pub fn spacing(&self) -> Option<usize> {
        self.spacing
    }
    /// Quantisation step of the node values (grid units). Default: `None`: searched
    /// under an error bound or a byte budget, else twice the fitted surface's RMS error.
    pub fn value_step(&self) -> Option<f64> {
        self.value_step
    }
    /// Base quantisation step of a detail layer (grid units: wavelet coefficients of what
    /// the lattice leaves, see `docs/format.md`). Default: `None`: searched under a byte
    /// budget or an RMS target, else no detail layer.
    pub fn detail_step(&self) -> Option<f64> {
        self.detail_step
    }

    /// Sets the spacing.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `cells` is odd and at most 1,023.
    pub fn with_spacing(mut self, cells: usize) -> Result<Self> {
        self.spacing = Some(cells);
        self.checked()
    }
    /// Sets the value step.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `q` is finite and > 0.
    pub fn with_value_step(mut self, q: f64) -> Result<Self> {
        self.value_step = Some(q);
        self.checked()
    }
    /// Sets the detail layer's base step.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `d` is finite and > 0.
    pub fn with_detail_step(mut self, d: f64) -> Result<Self> {
        self.detail_step = Some(d);
        self.checked()
    }

    fn checked(self) -> Result<Self> {
        self.validate()?;
        Ok(self)
    }

    /// Checks every field (the setters' rules).
    pub(crate) fn validate(&self) -> Result<()> {
        if let Some(s) = self.spacing {
            if s % 2 == 0 || s > crate::codec::lattice::MAX_SPACING {
                return Err(Error::config(format!(
                    "lattice spacing must be odd and at most {} (was {s})",
                    crate::codec::lattice::MAX_SPACING
                )));
            }
        }
        check_value_step(self.value_step)?;
        if let Some(d) = self.detail_step {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::config(format!(
                    "detail step must be finite and > 0 (was {d})"
                )));
            }
        }
        Ok(())
    }
}

/// Whether a grid is cut into tiles (see [`crate::layout`]).
///
/// ```
/// use odetlap::{compress_with, inspect, CompressConfig, Grid, RasterMeta, SampleType, Tiles, Tiling};
///
/// let grid = Grid::from_fn(100, 90, |r, c| (r + 2 * c) as f64);
/// let config = CompressConfig::default()
///     .with_tiles(Tiles::Always(Tiling::new(32, 0)?))?;
/// let file = compress_with(&grid, &RasterMeta::new(SampleType::I16), &config)?.bytes;
/// // 100 x 90 cells in tiles of at most 32: 4 x 3 of them.
/// assert_eq!(inspect(&file)?.tiles.map(|t| t.1), Some(12));
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Tiles {
    /// The method's own: the lattice method cuts grids over 1,024 cells a side into
    /// even tiles of at most 1,024 cells (no margins); the research loop cuts grids over
    /// [`Tiles::AUTO_ABOVE`] cells a side into [`Tiling::SMALL`] or [`Tiling::DEFAULT`]
    /// tiles.
    Auto,
    /// Never: one solve over the whole grid, however large.
    Never,
    /// Always these tiles.
    Always(Tiling),
}

impl Tiles {
    /// Side above which [`Tiles::Auto`] cuts a grid.
    pub const AUTO_ABOVE: usize = 512;

    /// The tiling for a `rows` x `cols` grid, if any, when [`Tiles::Auto`] means `auto`.
    ///
    /// ```
    /// use odetlap::{Tiles, Tiling};
    ///
    /// assert_eq!(Tiles::Auto.for_grid_with(400, 600, Tiling::DEFAULT), Some(Tiling::DEFAULT));
    /// assert_eq!(Tiles::Auto.for_grid_with(400, 500, Tiling::DEFAULT), None); // 512 a side at most
    /// assert_eq!(Tiles::Never.for_grid_with(9000, 9000, Tiling::DEFAULT), None);
    /// ```
    pub fn for_grid_with(&self, rows: usize, cols: usize, auto: Tiling) -> Option<Tiling> {
        match *self {
            Tiles::Auto if rows.max(cols) > Self::AUTO_ABOVE => Some(auto),
            Tiles::Auto | Tiles::Never => None,
            Tiles::Always(t) => Some(t),
        }
    }
}

/// When compression stops short of its target: an RMS error to reach, a point count
/// (the lattice's nodes), and for the research loop a relative RMS and an iteration
/// count. Set through [`CompressConfig`]'s setters.
///
/// ```
/// use odetlap::CompressConfig;
///
/// let stop = CompressConfig::lattice().with_max_rms(0.8)?.stop();
/// assert_eq!((stop.max_rms(), stop.points()), (Some(0.8), None));
/// assert_eq!(CompressConfig::lattice().with_points(500)?.stop().points(), Some(500));
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StopRules {
    pub(crate) max_rms: Option<f64>,
    pub(crate) points: Option<usize>,
    #[cfg(feature = "research")]
    pub(crate) rel_rms: Option<f64>,
    #[cfg(feature = "research")]
    pub(crate) iterations: Option<usize>,
}

impl StopRules {
    /// The point budget of the research loop when no stopping rule is given (the paper's
    /// Table 2).
    #[cfg(feature = "research")]
    pub const DEFAULT_POINTS: usize = 1000;

    /// The smallest file whose RMS error is at most this (grid units). Default: unset.
    pub fn max_rms(&self) -> Option<f64> {
        self.max_rms
    }
    /// This many points stored: the lattice spacing whose nodes come nearest the count.
    /// Default: unset.
    pub fn points(&self) -> Option<usize> {
        self.points
    }
    /// Research: the loop stops once the RMS error divided by the first approximation's
    /// is at most this. Default: unset.
    #[cfg(feature = "research")]
    pub fn rel_rms(&self) -> Option<f64> {
        self.rel_rms
    }
    /// Research: the loop stops after this many refinement iterations (0: keep the
    /// initial set only). Default: unset.
    #[cfg(feature = "research")]
    pub fn iterations(&self) -> Option<usize> {
        self.iterations
    }

    /// Research: the loop's rules in force: these, or a budget of
    /// [`Self::DEFAULT_POINTS`] when none is set.
    #[cfg(feature = "research")]
    pub fn effective(&self) -> StopRules {
        if self.max_rms.is_none()
            && self.rel_rms.is_none()
            && self.points.is_none()
            && self.iterations.is_none()
        {
            StopRules {
                points: Some(Self::DEFAULT_POINTS),
                ..*self
            }
        } else {
            *self
        }
    }
}

/// Settings of [`crate::compress_with`]. [`CompressConfig::default`] is what
/// [`crate::compress`] and the command line take with no options: the lattice method,
/// every valid cell within 1% of the grid's elevation range. Built with the `with_*`
/// setters (those whose value has a restricted range return `Result`), read with the
/// getters of the same names.
///
/// ```
/// use odetlap::{compress_with, CompressConfig, Grid, RasterMeta, SampleType};
///
/// let grid = Grid::from_fn(64, 64, |r, c| (200.0 + 9.0 * (r as f64 / 6.0).sin() * (c as f64 / 8.0).cos()).round());
/// let config = CompressConfig::default().with_bytes(600)?;
/// let out = compress_with(&grid, &RasterMeta::new(SampleType::I16), &config)?;
/// assert!(out.bytes.len() <= 600);
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// The setters refuse values out of range; the getters give what is set:
///
/// ```
/// use odetlap::{CompressConfig, Tiles};
///
/// let c = CompressConfig::default()
///     .with_max_error(2.0)?
///     .with_r(0.05)?
///     .with_tiles(Tiles::Never)?
///     .with_tag("source", "SRTM N44W072")?;
/// assert_eq!((c.max_error(), c.bytes(), c.r(), c.tiles()), (Some(2.0), None, 0.05, Tiles::Never));
/// assert_eq!(c.range_fraction(), None); // a bound replaces the default target
/// assert_eq!(c.tags(), [("source".to_string(), "SRTM N44W072".to_string())]);
/// assert_eq!(c.without_max_error().max_error(), None);
/// assert!(CompressConfig::default().with_max_error(-1.0).is_err());
/// assert!(CompressConfig::default().with_bytes(0).is_err());
/// assert_eq!(CompressConfig::default().range_fraction(), Some(0.01));
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct CompressConfig {
    pub(crate) r: f64,
    pub(crate) stop: StopRules,
    pub(crate) tiles: Tiles,
    pub(crate) method: Method,
    pub(crate) max_error: Option<f64>,
    pub(crate) bytes: Option<usize>,
    /// The default target: every valid cell within this fraction of the elevation range
    /// (cleared by any other target or method).
    pub(crate) range_fraction: Option<f64>,
    /// The caller's tags, written into the file's metadata.
    pub(crate) tags: Vec<(String, String)>,
    /// How hard the lattice method searches (1 to 9).
    pub(crate) effort: u8,
    /// The research methods' settings.
    #[cfg(feature = "research")]
    pub(crate) research: ResearchSettings,
}

/// The paper's loop's settings inside a [`CompressConfig`] (research).
#[cfg(feature = "research")]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ResearchSettings {
    pub initial: InitialSelection,
    pub initial_points: usize,
    pub per_iteration: usize,
    pub forbidden_zone: usize,
    pub seed: u64,
    pub z_step: Option<f64>,
    pub scheme: PointScheme,
    pub solves: LoopSolves,
}

#[cfg(feature = "research")]
impl ResearchSettings {
    /// The paper's Table 2.
    const PAPER: ResearchSettings = ResearchSettings {
        initial: InitialSelection::Random,
        initial_points: 100,
        per_iteration: 10,
        forbidden_zone: 5,
        seed: 1,
        z_step: None,
        scheme: PointScheme::XySortedDeltaXyz,
        solves: LoopSolves::Exact,
    };
}

impl Default for CompressConfig {
    /// The lattice method, every valid cell within 1% of the grid's elevation range
    /// ([`crate::Config::DEFAULT_RANGE_FRACTION`]): the same file as [`crate::compress`]
    /// with [`crate::Config::default`] and `odetlap compress` with no options.
    fn default() -> Self {
        Self {
            r: 0.01,
            stop: StopRules::default(),
            tiles: Tiles::Auto,
            method: Method::Lattice(LatticeParams::default()),
            max_error: None,
            bytes: None,
            range_fraction: Some(crate::Config::DEFAULT_RANGE_FRACTION),
            tags: Vec::new(),
            effort: Self::DEFAULT_EFFORT,
            #[cfg(feature = "research")]
            research: ResearchSettings::PAPER,
        }
    }
}

impl CompressConfig {
    /// The lattice method with no target set (the targets are set by the `with_*`
    /// setters; with none, [`LatticeParams::DEFAULT_SPACING`] and a value step of twice
    /// the fitted surface's RMS error, no correction layer).
    pub fn lattice() -> Self {
        Self {
            range_fraction: None,
            ..Self::default()
        }
    }

    /// Research: the paper's method with the settings of its Table 2 (a random initial
    /// set of 100 points, 10 added an iteration, a forbidden zone of 5, R = 0.01, 1000
    /// points); its files are research containers, not the `.odtl` format.
    #[cfg(feature = "research")]
    pub fn paper() -> Self {
        Self {
            method: Method::Paper,
            ..Self::lattice()
        }
    }

    /// The default target's fraction of the elevation range, if it stands (no other
    /// target or method was set).
    pub fn range_fraction(&self) -> Option<f64> {
        self.range_fraction
    }
}

impl CompressConfig {
    /// Default quantisation step of the research methods on float rasters.
    #[cfg(feature = "research")]
    pub const DEFAULT_FLOAT_Z_STEP: f64 = 0.01;

    /// Smoothness weight R of the Laplacian equations against the point equations.
    /// Default: 0.01.
    pub fn r(&self) -> f64 {
        self.r
    }
    /// When to stop short of the target. Default: no rule set.
    pub fn stop(&self) -> StopRules {
        self.stop
    }
    /// Whether the grid is cut into tiles. Default: [`Tiles::Auto`].
    pub fn tiles(&self) -> Tiles {
        self.tiles
    }
    /// The method and its settings. Default: [`Method::Lattice`] with its defaults.
    pub fn method(&self) -> Method {
        self.method
    }
    /// Largest error allowed on any valid cell: a correction layer brings every cell
    /// within it, checked by decoding. Default: unset (the default target, 1% of the
    /// range, stands for it: [`Self::range_fraction`]).
    pub fn max_error(&self) -> Option<f64> {
        self.max_error
    }
    /// Largest file in bytes: the lattice spacing, its value step, the detail and
    /// correction layers are searched for the best balance of errors that fits (of the
    /// candidates within 3% of the lowest RMS, the smallest RMS² · max, its corrected
    /// cells moved no farther than the bound needs; with [`Self::max_error`]: the
    /// smallest RMS within that bound). Default: unset.
    pub fn bytes(&self) -> Option<usize> {
        self.bytes
    }

    fn checked(self) -> Result<Self> {
        self.validate()?;
        Ok(self)
    }

    /// Sets the point count: the lattice spacing whose nodes come nearest it (the paper's
    /// loop: its point budget).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for 0.
    pub fn with_points(mut self, n: usize) -> Result<Self> {
        self.range_fraction = None;
        self.stop.points = Some(n);
        self.checked()
    }
    /// Sets the RMS target: the smallest file whose RMS error is at most `rms`.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `rms` is finite and >= 0.
    pub fn with_max_rms(mut self, rms: f64) -> Result<Self> {
        self.range_fraction = None;
        self.stop.max_rms = Some(rms);
        self.checked()
    }
    /// Sets R.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `r` is finite and > 0.
    pub fn with_r(mut self, r: f64) -> Result<Self> {
        self.r = r;
        self.checked()
    }
    /// Sets the tiling (a [`Tiling`] is valid by construction).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for tiles with a margin under [`Method::Lattice`] (its
    /// tiles do not overlap).
    pub fn with_tiles(mut self, tiles: Tiles) -> Result<Self> {
        self.tiles = tiles;
        self.checked()
    }
    /// Sets the byte budget (a research `Method::Paper` config switches to the fitted
    /// method with default settings).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for 0.
    pub fn with_bytes(mut self, n: usize) -> Result<Self> {
        self.range_fraction = None;
        self.bytes = Some(n);
        #[cfg(feature = "research")]
        if self.method == Method::Paper {
            self.method = Method::Fitted(FitParams::default());
        }
        self.checked()
    }
    /// Sets the method.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for settings the method does not take (research: the
    /// paper's method with an error bound or a byte budget).
    pub fn with_method(mut self, method: Method) -> Result<Self> {
        if !matches!(method, Method::Lattice(_)) {
            self.range_fraction = None;
        }
        self.method = method;
        self.checked()
    }
    /// Sets the error bound: every valid cell within `e` of the original (a research
    /// `Method::Paper` config switches to the fitted method with default settings).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `e` is finite and >= 0.
    pub fn with_max_error(mut self, e: f64) -> Result<Self> {
        self.range_fraction = None;
        self.max_error = Some(e);
        #[cfg(feature = "research")]
        if self.method == Method::Paper {
            self.method = Method::Fitted(FitParams::default());
        }
        self.checked()
    }
    /// The caller's tags (key, value), in the order given: written into the file's
    /// metadata (`Metadata::tags`), as GeoTIFF and zarr attributes carry a dataset's own
    /// names and values. Default: none.
    pub fn tags(&self) -> &[(String, String)] {
        &self.tags
    }
    /// Adds a tag. Under a byte budget the tags' bytes count against the budget.
    ///
    /// ```
    /// use odetlap::{compress_with, inspect, CompressConfig, Grid, RasterMeta, SampleType};
    ///
    /// let grid = Grid::from_fn(30, 30, |r, c| (r + c) as f64);
    /// let config = CompressConfig::default().with_tag("source", "SRTM 1 arc-second")?;
    /// let file = compress_with(&grid, &RasterMeta::new(SampleType::I16), &config)?.bytes;
    /// let tags = inspect(&file)?.metadata.tags;
    /// assert_eq!(tags, [("source".to_string(), "SRTM 1 arc-second".to_string())]);
    /// # Ok::<(), odetlap::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for an empty key, a key given twice, a key or value over
    /// [`Self::MAX_TAG_BYTES`] bytes, or tags over [`Self::MAX_TAGS_BYTES`] bytes in all.
    pub fn with_tag(mut self, key: impl Into<String>, value: impl Into<String>) -> Result<Self> {
        self.tags.push((key.into(), value.into()));
        self.checked()
    }
    /// The largest key or value of a tag, in bytes.
    pub const MAX_TAG_BYTES: usize = 1 << 16;
    /// The largest tags in all (keys and values), in bytes.
    pub const MAX_TAGS_BYTES: usize = 1 << 20;

    /// The lowest effort level: the fastest search.
    pub const MIN_EFFORT: u8 = crate::lattice::effort::MIN;
    /// The highest effort level: the widest search.
    pub const MAX_EFFORT: u8 = crate::lattice::effort::MAX;
    /// The effort level when none is given.
    pub const DEFAULT_EFFORT: u8 = crate::lattice::effort::DEFAULT;

    /// How hard the lattice method searches within an error bound, from
    /// [`Self::MIN_EFFORT`] (one lattice under a detail layer, its step walked on
    /// predicted sizes) to [`Self::MAX_EFFORT`] (plain lattices, five detail spacings,
    /// longer walks). Every level meets the bound exactly; the file's decoding does not
    /// depend on it; the file records it when the search chose anything. Under a byte
    /// budget or an RMS target every level runs the same search (for now). Default:
    /// [`Self::DEFAULT_EFFORT`]. See `docs/results.md` for each level's sizes and times.
    ///
    /// ```
    /// use odetlap::{compress_with, inspect, CompressConfig, Grid, RasterMeta, SampleType};
    ///
    /// let grid = Grid::from_fn(90, 80, |r, c| (300.0 + 30.0 * (r as f64 / 7.0).sin() * (c as f64 / 9.0).cos()).round());
    /// let config = CompressConfig::lattice().with_max_error(1.0)?.with_effort(1)?;
    /// let file = compress_with(&grid, &RasterMeta::new(SampleType::I16), &config)?;
    /// assert!(file.stats.max_abs <= 1.0);
    /// assert_eq!(inspect(&file.bytes)?.metadata.effort, Some(1));
    /// assert!(CompressConfig::default().with_effort(10).is_err());
    /// # Ok::<(), odetlap::Error>(())
    /// ```
    pub fn effort(&self) -> u8 {
        self.effort
    }
    /// Sets the effort level.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `level` is from [`Self::MIN_EFFORT`] to
    /// [`Self::MAX_EFFORT`].
    pub fn with_effort(mut self, level: u8) -> Result<Self> {
        self.effort = level;
        self.checked()
    }

    /// Drops the error bound.
    pub fn without_max_error(mut self) -> Self {
        self.max_error = None;
        self
    }

    /// Checks every field against its allowed range: the one place of these rules.
    pub(crate) fn validate(&self) -> Result<()> {
        positive("r", self.r)?;
        if let Some(m) = self.stop.max_rms {
            if !(m.is_finite() && m >= 0.0) {
                return Err(Error::config(format!(
                    "max_rms must be finite and >= 0 (was {m})"
                )));
            }
        }
        if let Tiles::Always(t) = self.tiles {
            t.validate()?;
        }
        if self.stop.points == Some(0) {
            return Err(Error::config("points must be >= 1 (was 0)"));
        }
        if let Some(e) = self.max_error {
            if !(e.is_finite() && e >= 0.0) {
                return Err(Error::config(format!(
                    "max_error must be finite and >= 0 (was {e})"
                )));
            }
        }
        self.validate_tags()?;
        if !(Self::MIN_EFFORT..=Self::MAX_EFFORT).contains(&self.effort) {
            return Err(Error::config(format!(
                "the effort level must be from {} to {} (was {})",
                Self::MIN_EFFORT,
                Self::MAX_EFFORT,
                self.effort
            )));
        }
        if self.bytes == Some(0) {
            return Err(Error::config("the byte budget must be > 0"));
        }
        #[cfg(feature = "research")]
        self.validate_research()?;
        match self.method {
            Method::Lattice(l) => self.validate_lattice(&l),
            #[cfg(feature = "research")]
            Method::Fitted(f) => f.validate(),
            #[cfg(feature = "research")]
            Method::Paper => Ok(()),
        }
    }

    /// The rules of [`Method::Lattice`]: its settings, the stopping rules it honours, and
    /// one choice of the lattice and the file at a time.
    fn validate_lattice(&self, l: &LatticeParams) -> Result<()> {
        l.validate()?;
        let stop = self.stop;
        #[cfg(feature = "research")]
        if stop.rel_rms.is_some() || stop.iterations.is_some() {
            return Err(Error::config(
                "the lattice method stops on an error bound, a byte budget, an RMS error or a point count, not on a relative RMS or iterations",
            ));
        }
        let searched = self.bytes.is_some() || stop.max_rms.is_some();
        if self.bytes.is_some() && stop.max_rms.is_some() {
            return Err(Error::config(
                "a byte budget and an RMS target both choose the file: give one of them",
            ));
        }
        if l.detail_step.is_some() && searched {
            return Err(Error::config(
                "the detail step is searched under a byte budget or an RMS target: leave it out or give neither",
            ));
        }
        if stop.points.is_some() && l.spacing.is_some() {
            return Err(Error::config(
                "a point count and a lattice spacing both choose the lattice: give one of them",
            ));
        }
        if let Tiles::Always(t) = self.tiles {
            if t.margin != 0 {
                return Err(Error::config(format!(
                    "lattice tiles do not overlap: the margin must be 0 (was {})",
                    t.margin
                )));
            }
        }
        Ok(())
    }
}

impl CompressConfig {
    /// The rules on tags: non-empty keys, each once, within the sizes.
    fn validate_tags(&self) -> Result<()> {
        let mut total = 0usize;
        for (i, (k, v)) in self.tags.iter().enumerate() {
            if k.is_empty() {
                return Err(Error::config("a tag's key must not be empty"));
            }
            if self.tags[..i].iter().any(|(seen, _)| seen == k) {
                return Err(Error::config(format!("the tag {k:?} is given twice")));
            }
            if k.len().max(v.len()) > Self::MAX_TAG_BYTES {
                return Err(Error::config(format!(
                    "the tag {:?}: a key or value over {} bytes",
                    k.chars().take(40).collect::<String>(),
                    Self::MAX_TAG_BYTES
                )));
            }
            total += k.len() + v.len();
        }
        if total > Self::MAX_TAGS_BYTES {
            return Err(Error::config(format!(
                "the tags take {total} bytes, over {}",
                Self::MAX_TAGS_BYTES
            )));
        }
        #[cfg(feature = "research")]
        if !self.tags.is_empty() && !matches!(self.method, Method::Lattice(_)) {
            return Err(Error::config(
                "tags go into an .odtl file's metadata: the research methods' container has none",
            ));
        }
        Ok(())
    }
}

/// The research methods' settings of a [`CompressConfig`]: read and set here, in the
/// `research` feature.
#[cfg(feature = "research")]
impl CompressConfig {
    /// Research: how the initial points are chosen. Default: [`InitialSelection::Random`].
    pub fn initial(&self) -> InitialSelection {
        self.research.initial
    }
    /// Research: number of initial points. Default: 100. Capped at the point budget.
    pub fn initial_points(&self) -> usize {
        self.research.initial_points
    }
    /// Research: points added per refinement iteration (k). Default: 10.
    pub fn per_iteration(&self) -> usize {
        self.research.per_iteration
    }
    /// Research: forbidden zone F: a candidate within Chebyshev distance F of a point
    /// added in the same iteration is skipped. 0 turns the zone off. Default: 5.
    pub fn forbidden_zone(&self) -> usize {
        self.research.forbidden_zone
    }
    /// Research: seed of the random generator. Default: 1.
    pub fn seed(&self) -> u64 {
        self.research.seed
    }
    /// Research: quantisation step of the stored elevations. `None`: 1 for integer
    /// rasters (exact), 0.01 for float rasters. Default: `None`.
    pub fn z_step(&self) -> Option<f64> {
        self.research.z_step
    }
    /// Research: how the point set is sorted and predicted before bzip2 (paper section
    /// 5). Default: scheme 3.
    pub fn scheme(&self) -> PointScheme {
        self.research.scheme
    }
    /// Research: how the loop solves between iterations. Default: [`LoopSolves::Exact`].
    pub fn solves(&self) -> LoopSolves {
        self.research.solves
    }
    /// Research: the quantisation step for a raster of `sample_type`: [`Self::z_step`],
    /// or 1 for integer types and [`Self::DEFAULT_FLOAT_Z_STEP`] for floats.
    pub fn z_step_for(&self, sample_type: crate::meta::SampleType) -> f64 {
        self.research.z_step.unwrap_or(if sample_type.is_integer() {
            1.0
        } else {
            Self::DEFAULT_FLOAT_Z_STEP
        })
    }

    /// Research: sets the number of refinement iterations.
    pub fn with_iterations(mut self, n: usize) -> Self {
        self.range_fraction = None;
        self.stop.iterations = Some(n);
        self
    }
    /// Research: sets the RMS target relative to the first approximation's.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `fraction` is finite and > 0.
    pub fn with_rel_rms(mut self, fraction: f64) -> Result<Self> {
        self.range_fraction = None;
        self.stop.rel_rms = Some(fraction);
        self.checked()
    }
    /// Research: sets how the initial points are chosen.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a level-set slice that is not finite and > 0.
    pub fn with_initial(mut self, initial: InitialSelection) -> Result<Self> {
        self.research.initial = initial;
        self.checked()
    }
    /// Research: sets the number of initial points.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for 0.
    pub fn with_initial_points(mut self, n: usize) -> Result<Self> {
        self.research.initial_points = n;
        self.checked()
    }
    /// Research: sets the points added per iteration.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for 0.
    pub fn with_per_iteration(mut self, k: usize) -> Result<Self> {
        self.research.per_iteration = k;
        self.checked()
    }
    /// Research: sets the forbidden zone.
    pub fn with_forbidden_zone(mut self, f: usize) -> Self {
        self.research.forbidden_zone = f;
        self
    }
    /// Research: sets the quantisation step of the stored elevations.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `step` is finite and > 0.
    pub fn with_z_step(mut self, step: f64) -> Result<Self> {
        self.research.z_step = Some(step);
        self.checked()
    }
    /// Research: sets the point scheme.
    pub fn with_scheme(mut self, scheme: PointScheme) -> Self {
        self.research.scheme = scheme;
        self
    }
    /// Research: sets how the loop solves.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a window under 5 cells or an exact solve every 0
    /// iterations.
    pub fn with_solves(mut self, solves: LoopSolves) -> Result<Self> {
        self.research.solves = solves;
        self.checked()
    }
    /// Research: sets the seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.research.seed = seed;
        self
    }
    /// Research: the tiling of the paper's loop for a `rows` x `cols` grid, if any.
    /// [`Tiles::Auto`] takes [`Tiling::SMALL`] when no point budget is shared between the
    /// tiles: an RMS target ([`StopRules::max_rms`], [`StopRules::rel_rms`]) or an
    /// iteration count without [`StopRules::points`], or [`Self::max_error`] with the
    /// default rules. Each tile then stops on its own, and the loop's cost grows with the
    /// cube of a tile's points, so small tiles are much faster: on the 2014x2199 GEBCO DEM
    /// at RMS 40, 17.9 s against 100 s with 128-cell tiles and a smaller file; within
    /// 20 m, 2.6 s against 47 s with 256-cell tiles, 2% smaller, and decoded in 1.3 s
    /// against 16.6 s. Otherwise [`Tiling::DEFAULT`]: a point budget is shared by a pilot
    /// solve, and small tiles lose RMS at the same count (9.5% at 128 cells on a
    /// 1024x1024 GEBCO window, 1.6% at 256).
    pub fn tiling(&self, rows: usize, cols: usize) -> Option<Tiling> {
        let budget = if self.max_error.is_some() && self.stop == StopRules::default() {
            false
        } else {
            self.stop.effective().points.is_some()
        };
        let auto = if budget || self.bytes.is_some() {
            Tiling::DEFAULT
        } else {
            Tiling::SMALL
        };
        self.tiles.for_grid_with(rows, cols, auto)
    }

    /// The research rules: the loop's settings, and the paper's method has no bound.
    fn validate_research(&self) -> Result<()> {
        let rs = &self.research;
        if let Some(r) = self.stop.rel_rms {
            positive("rel_rms", r)?;
        }
        if let Some(z) = rs.z_step {
            positive("z_step", z)?;
        }
        if rs.initial_points == 0 {
            return Err(Error::config("initial_points must be >= 1 (was 0)"));
        }
        if let InitialSelection::LevelSets { slice: Some(h) } = rs.initial {
            positive("lsc slice", h)?;
        }
        if rs.per_iteration == 0 {
            return Err(Error::config("per_iteration must be >= 1 (was 0)"));
        }
        if let LoopSolves::Windowed {
            window,
            exact_every,
        } = rs.solves
        {
            if window < 5 || exact_every == 0 {
                return Err(Error::config(format!(
                    "windowed solves need window >= 5 and exact_every >= 1 (were {window}, {exact_every})"
                )));
            }
        }
        if self.method == Method::Paper {
            if self.max_error.is_some() {
                return Err(Error::config(
                    "max_error needs the fitted or lattice method (the paper's format has no correction layer)",
                ));
            }
            if self.bytes.is_some() {
                return Err(Error::config(
                    "a byte budget needs the fitted or lattice method",
                ));
            }
        }
        Ok(())
    }
}
