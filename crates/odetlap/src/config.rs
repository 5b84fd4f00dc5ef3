//! Compression settings with documented defaults. Every rule on them lives in one place,
//! the `validate()` of each type: the setters that take a value with a restricted range
//! run it and return `Result`, so a configuration out of range cannot be built (the
//! fields are read through getters), and the library runs it again before any work.

use crate::codec::PointScheme;
use crate::error::{Error, Result};
use crate::layout::Tiling;

/// How the initial point set is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum InitialSelection {
    /// Cells drawn uniformly at random (without repetition) from the valid cells, with a
    /// seeded generator so a run is reproducible (paper 4.1.1).
    Random,
    /// The first vertices of Franklin's greedy TIN insertion (paper 2.2, 4.1.2): the four
    /// corners, then the cell farthest from its triangle's plane, worst first.
    Tin,
    /// The same TIN split breadth first: no triangle before an older one (paper 4.1.2
    /// read literally).
    TinBreadthFirst,
    /// Visibility index (paper 4.1.3): cells that see little of their 25-cell neighbourhood
    /// are likelier.
    Visibility,
    /// Level-set components (paper 4.1.4): elevation slices `slice` high (`None`: a
    /// twentieth of the range), the extreme slices and every component favoured.
    LevelSets {
        /// Slice height in grid units.
        slice: Option<f64>,
    },
    /// A regular lattice reaching the borders, topped up at random to the count.
    Lattice,
}

/// How the refinement loop solves between iterations. The decoder always solves
/// exactly; this only changes which points the loop picks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum LoopSolves {
    /// An exact global solve after every iteration.
    Exact,
    /// After each iteration, re-solve `window` x `window` cells around each new point
    /// (the rest held fixed); an exact global solve every `exact_every` iterations, and
    /// before a stopping rule on the error is trusted.
    Windowed {
        /// Side of the square window, in cells (at least 5).
        window: usize,
        /// Exact solve every this many iterations (at least 1).
        exact_every: usize,
    },
}

/// How the points and their values are chosen and stored.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Method {
    /// The paper: an initial set and greedy refinement, the original elevations stored,
    /// point schemes and bzip2 (format version 1, or 4 when tiled).
    Paper,
    /// Beyond the paper: a lattice plus extra points where the error stays large, values
    /// fitted by least squares over every valid cell, quantised and range coded (format
    /// version 3; grids that are tiled fall back to [`Method::Paper`] for now).
    Fitted(FitParams),
    /// Beyond the paper: a block-centred lattice whose values are fitted by least squares
    /// over every valid cell, solved and fitted exactly in the DCT domain (cost linear in
    /// the cells, whatever the number of points), quantised and range coded, with an
    /// optional correction layer (format version 7). Runs on any grid: in one piece, or
    /// in tiles without margins that each hold their own lattice and layer (see
    /// [`Tiles`]: by default grids over 1,024 cells a side).
    Lattice(LatticeParams),
}

/// Settings of [`Method::Lattice`].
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

/// Settings of [`Method::Fitted`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct FitParams {
    pub(crate) spacing: Option<f64>,
    pub(crate) extras: usize,
    pub(crate) rounds: usize,
    pub(crate) zone: usize,
    pub(crate) value_step: Option<f64>,
    pub(crate) fit_iterations: usize,
}

impl Default for FitParams {
    fn default() -> Self {
        Self {
            spacing: None,
            extras: 400,
            rounds: 2,
            zone: 3,
            value_step: None,
            fit_iterations: 15,
        }
    }
}

impl FitParams {
    /// Lattice spacing when none is given and nothing is searched.
    pub const DEFAULT_SPACING: f64 = 6.0;

    /// Cells between lattice lines (the lines at the borders included), at least 1.
    /// Default: `None`: [`FitParams::DEFAULT_SPACING`], or searched when a byte budget or
    /// an error bound is set (and then the extra points scale with the lattice).
    pub fn spacing(&self) -> Option<f64> {
        self.spacing
    }
    /// Extra points, in cells of the largest error. Default: 400.
    pub fn extras(&self) -> usize {
        self.extras
    }
    /// Rounds in which the extra points are added, values refitted after each. Default: 2.
    pub fn rounds(&self) -> usize {
        self.rounds
    }
    /// Forbidden zone among the extra points of one round (Chebyshev cells). Default: 3.
    pub fn zone(&self) -> usize {
        self.zone
    }
    /// Quantisation step of the fitted values, in grid units. Default: `None`, twice the
    /// RMS error of the fitted surface (so the quantisation adds little error).
    pub fn value_step(&self) -> Option<f64> {
        self.value_step
    }
    /// Conjugate-gradient iterations per fit, at most. Default: 15.
    pub fn fit_iterations(&self) -> usize {
        self.fit_iterations
    }

    /// Sets the lattice spacing (cells between lines).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `cells` is finite and at least 1.
    pub fn with_spacing(mut self, cells: f64) -> Result<Self> {
        self.spacing = Some(cells);
        self.checked()
    }
    /// Sets the number of extra points.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for extra points without a round (set the rounds first).
    pub fn with_extras(mut self, n: usize) -> Result<Self> {
        self.extras = n;
        self.checked()
    }
    /// Sets the rounds of extra points.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for no round while there are extra points (set the extra
    /// points to 0 first).
    pub fn with_rounds(mut self, n: usize) -> Result<Self> {
        self.rounds = n;
        self.checked()
    }
    /// Sets the forbidden zone among the extra points of one round.
    pub fn with_zone(mut self, cells: usize) -> Self {
        self.zone = cells;
        self
    }
    /// Sets the quantisation step of the values.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `q` is finite and > 0.
    pub fn with_value_step(mut self, q: f64) -> Result<Self> {
        self.value_step = Some(q);
        self.checked()
    }

    fn checked(self) -> Result<Self> {
        self.validate()?;
        Ok(self)
    }

    /// Checks every field (the setters' rules).
    pub(crate) fn validate(&self) -> Result<()> {
        if let Some(s) = self.spacing {
            if !(s.is_finite() && s >= 1.0) {
                return Err(Error::config(format!(
                    "lattice spacing must be >= 1 cell (was {s})"
                )));
            }
        }
        check_value_step(self.value_step)?;
        if self.extras > 0 && self.rounds == 0 {
            return Err(Error::config("extra points need at least one round"));
        }
        Ok(())
    }
}

/// Checks a value step: finite and > 0 when given.
fn check_value_step(step: Option<f64>) -> Result<()> {
    match step {
        Some(q) if !(q.is_finite() && q > 0.0) => Err(Error::config(format!(
            "value step must be finite and > 0 (was {q})"
        ))),
        _ => Ok(()),
    }
}

/// Whether a grid is cut into tiles (see [`crate::layout`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Tiles {
    /// Tiles for grids with more than [`Tiles::AUTO_ABOVE`] cells on a side (smaller grids
    /// are one solve): [`Tiling::SMALL`] when no point budget is shared between the tiles,
    /// else [`Tiling::DEFAULT`] (see [`CompressConfig::tiling`]).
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
    pub fn for_grid_with(&self, rows: usize, cols: usize, auto: Tiling) -> Option<Tiling> {
        match *self {
            Tiles::Auto if rows.max(cols) > Self::AUTO_ABOVE => Some(auto),
            Tiles::Auto | Tiles::Never => None,
            Tiles::Always(t) => Some(t),
        }
    }
}

/// When the refinement loop stops. The loop stops at the first rule that holds; when no
/// rule is set, [`StopRules::DEFAULT_POINTS`] points is the budget. Set through
/// [`CompressConfig`]'s setters.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StopRules {
    pub(crate) max_rms: Option<f64>,
    pub(crate) rel_rms: Option<f64>,
    pub(crate) points: Option<usize>,
    pub(crate) iterations: Option<usize>,
}

impl StopRules {
    /// The point budget when no stopping rule is given (the paper's Table 2).
    pub const DEFAULT_POINTS: usize = 1000;

    /// Stop once the RMS error is at most this (grid units). Default: unset.
    pub fn max_rms(&self) -> Option<f64> {
        self.max_rms
    }
    /// Stop once the RMS error divided by the first approximation's is at most this.
    /// Default: unset.
    pub fn rel_rms(&self) -> Option<f64> {
        self.rel_rms
    }
    /// Stop once this many points are stored (the total, initial points included).
    /// Default: unset, or 1000 when no rule is set.
    pub fn points(&self) -> Option<usize> {
        self.points
    }
    /// Stop after this many refinement iterations (0: keep the initial set only).
    /// Default: unset.
    pub fn iterations(&self) -> Option<usize> {
        self.iterations
    }

    /// The rules in force: these, or a budget of [`Self::DEFAULT_POINTS`] when none is set.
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

/// Settings of [`crate::compress_with`] and [`crate::refine()`]. [`CompressConfig::default`]
/// is what [`crate::compress`] and the command line take with no options: the lattice
/// method, every valid cell within 1% of the grid's elevation range;
/// [`CompressConfig::paper`] the paper's method with its Table 2's settings (research).
/// Built with the `with_*` setters (those whose value has a restricted range return
/// `Result`), read with the getters of the same names.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct CompressConfig {
    pub(crate) r: f64,
    pub(crate) initial: InitialSelection,
    pub(crate) initial_points: usize,
    pub(crate) per_iteration: usize,
    pub(crate) forbidden_zone: usize,
    pub(crate) seed: u64,
    pub(crate) stop: StopRules,
    pub(crate) z_step: Option<f64>,
    pub(crate) scheme: PointScheme,
    pub(crate) solves: LoopSolves,
    pub(crate) tiles: Tiles,
    pub(crate) method: Method,
    pub(crate) max_error: Option<f64>,
    pub(crate) bytes: Option<usize>,
    /// The default target: every valid cell within this fraction of the elevation range
    /// (cleared by any other target or method).
    pub(crate) range_fraction: Option<f64>,
}

impl Default for CompressConfig {
    /// The lattice method, every valid cell within 1% of the grid's elevation range
    /// ([`crate::Config::DEFAULT_RANGE_FRACTION`]): the same file as [`crate::compress`]
    /// with [`crate::Config::default`] and `odetlap compress` with no options.
    fn default() -> Self {
        Self {
            method: Method::Lattice(LatticeParams::default()),
            range_fraction: Some(crate::Config::DEFAULT_RANGE_FRACTION),
            ..Self::paper()
        }
    }
}

impl CompressConfig {
    /// The paper's method with the settings of its Table 2 (a random initial set of 100
    /// points, 10 added an iteration, a forbidden zone of 5, R = 0.01, 1000 points):
    /// research (its files are research containers, not the `.odtl` format).
    pub fn paper() -> Self {
        Self {
            r: 0.01,
            initial: InitialSelection::Random,
            initial_points: 100,
            per_iteration: 10,
            forbidden_zone: 5,
            seed: 1,
            stop: StopRules::default(),
            z_step: None,
            scheme: PointScheme::default(),
            solves: LoopSolves::Exact,
            tiles: Tiles::Auto,
            method: Method::Paper,
            max_error: None,
            bytes: None,
            range_fraction: None,
        }
    }

    /// The default target's fraction of the elevation range, if it stands (no other
    /// target or method was set).
    pub fn range_fraction(&self) -> Option<f64> {
        self.range_fraction
    }
}

impl CompressConfig {
    /// Default step for float rasters (metres for DEMs).
    pub const DEFAULT_FLOAT_Z_STEP: f64 = 0.01;

    /// Smoothness weight R of the Laplacian equations against the point equations.
    /// Default: 0.01.
    pub fn r(&self) -> f64 {
        self.r
    }
    /// How the initial points are chosen. Default: [`InitialSelection::Random`].
    pub fn initial(&self) -> InitialSelection {
        self.initial
    }
    /// Number of initial points. Default: 100. Capped at the point budget.
    pub fn initial_points(&self) -> usize {
        self.initial_points
    }
    /// Points added per refinement iteration (k). Default: 10.
    pub fn per_iteration(&self) -> usize {
        self.per_iteration
    }
    /// Forbidden zone F: a candidate within Chebyshev distance F of a point added in the
    /// same iteration is skipped. 0 turns the zone off. Default: 5.
    pub fn forbidden_zone(&self) -> usize {
        self.forbidden_zone
    }
    /// Seed of the random generator. Default: 1.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// When to stop. Default: no rule set (1000 points).
    pub fn stop(&self) -> StopRules {
        self.stop
    }
    /// Quantisation step of the stored elevations. `None`: 1 for integer rasters (exact),
    /// 0.01 for float rasters. Default: `None`.
    pub fn z_step(&self) -> Option<f64> {
        self.z_step
    }
    /// How the point set is sorted and predicted before bzip2 (paper section 5).
    /// Default: scheme 3.
    pub fn scheme(&self) -> PointScheme {
        self.scheme
    }
    /// How the loop solves between iterations. Default: [`LoopSolves::Exact`].
    pub fn solves(&self) -> LoopSolves {
        self.solves
    }
    /// Whether the grid is cut into tiles. Default: [`Tiles::Auto`].
    pub fn tiles(&self) -> Tiles {
        self.tiles
    }
    /// How points are chosen and stored. Default: [`Method::Lattice`] ([`Self::paper`]:
    /// [`Method::Paper`]).
    pub fn method(&self) -> Method {
        self.method
    }
    /// Largest error allowed on any valid cell ([`Method::Fitted`] and
    /// [`Method::Lattice`]): a correction layer brings every cell within it, checked by
    /// decoding. Default: unset.
    pub fn max_error(&self) -> Option<f64> {
        self.max_error
    }
    /// Largest file in bytes ([`Method::Lattice`] and [`Method::Fitted`]): the lattice
    /// spacing, its value step (or the extra points), the detail and correction layers
    /// are searched for the best balance of errors that fits (lattice: of the candidates
    /// within 3% of the lowest RMS, the smallest RMS² · max, its corrected cells moved no
    /// farther than the bound needs; fitted: the smallest RMS² · max; with
    /// [`Self::max_error`]: the smallest RMS within that bound).
    /// Default: unset.
    pub fn bytes(&self) -> Option<usize> {
        self.bytes
    }

    /// The quantisation step for a raster of `sample_type`: [`Self::z_step`], or 1 for
    /// integer types and [`Self::DEFAULT_FLOAT_Z_STEP`] for floats.
    pub fn z_step_for(&self, sample_type: crate::meta::SampleType) -> f64 {
        self.z_step.unwrap_or(if sample_type.is_integer() {
            1.0
        } else {
            Self::DEFAULT_FLOAT_Z_STEP
        })
    }

    fn checked(self) -> Result<Self> {
        self.validate()?;
        Ok(self)
    }

    /// Sets the point budget.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for 0.
    pub fn with_points(mut self, n: usize) -> Result<Self> {
        self.range_fraction = None;
        self.stop.points = Some(n);
        self.checked()
    }
    /// Sets the number of refinement iterations.
    pub fn with_iterations(mut self, n: usize) -> Self {
        self.range_fraction = None;
        self.stop.iterations = Some(n);
        self
    }
    /// Sets the absolute RMS target.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `rms` is finite and >= 0.
    pub fn with_max_rms(mut self, rms: f64) -> Result<Self> {
        self.range_fraction = None;
        self.stop.max_rms = Some(rms);
        self.checked()
    }
    /// Sets the RMS target relative to the first approximation's.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `fraction` is finite and > 0.
    pub fn with_rel_rms(mut self, fraction: f64) -> Result<Self> {
        self.range_fraction = None;
        self.stop.rel_rms = Some(fraction);
        self.checked()
    }
    /// Sets how the initial points are chosen.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a level-set slice that is not finite and > 0.
    pub fn with_initial(mut self, initial: InitialSelection) -> Result<Self> {
        self.initial = initial;
        self.checked()
    }
    /// Sets the number of initial points.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for 0.
    pub fn with_initial_points(mut self, n: usize) -> Result<Self> {
        self.initial_points = n;
        self.checked()
    }
    /// Sets the points added per iteration.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for 0.
    pub fn with_per_iteration(mut self, k: usize) -> Result<Self> {
        self.per_iteration = k;
        self.checked()
    }
    /// Sets the forbidden zone.
    pub fn with_forbidden_zone(mut self, f: usize) -> Self {
        self.forbidden_zone = f;
        self
    }
    /// Sets R.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `r` is finite and > 0.
    pub fn with_r(mut self, r: f64) -> Result<Self> {
        self.r = r;
        self.checked()
    }
    /// Sets the quantisation step of the stored elevations (the paper's method).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `step` is finite and > 0.
    pub fn with_z_step(mut self, step: f64) -> Result<Self> {
        self.z_step = Some(step);
        self.checked()
    }
    /// Sets the point scheme.
    pub fn with_scheme(mut self, scheme: PointScheme) -> Self {
        self.scheme = scheme;
        self
    }
    /// Sets how the loop solves.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a window under 5 cells or an exact solve every 0
    /// iterations.
    pub fn with_solves(mut self, solves: LoopSolves) -> Result<Self> {
        self.solves = solves;
        self.checked()
    }
    /// The tiling this configuration gives a `rows` x `cols` grid, if any. [`Tiles::Auto`]
    /// takes [`Tiling::SMALL`] when no point budget is shared between the tiles: an RMS
    /// target ([`StopRules::max_rms`], [`StopRules::rel_rms`]) or an iteration count
    /// without [`StopRules::points`], or [`Self::max_error`] with the default rules (a
    /// lattice and a correction layer). Each tile then stops on its own, and the loop's
    /// cost grows with the cube of a tile's points, so small tiles are much faster: on the
    /// 2014x2199 GEBCO DEM at RMS 40, 17.9 s against 100 s with 128-cell tiles and a
    /// smaller file; within 20 m, 2.6 s against 47 s with 256-cell tiles, 2% smaller, and
    /// decoded in 1.3 s against 16.6 s. Otherwise [`Tiling::DEFAULT`]: a point budget is
    /// shared by a pilot solve, and small tiles lose RMS at the same count (9.5% at 128
    /// cells on a 1024x1024 GEBCO window, 1.6% at 256).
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

    /// Sets the tiling (a [`Tiling`] is valid by construction).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for tiles with a margin under [`Method::Lattice`] (its
    /// tiles do not overlap).
    pub fn with_tiles(mut self, tiles: Tiles) -> Result<Self> {
        self.tiles = tiles;
        self.checked()
    }
    /// Sets the seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
    /// Sets the byte budget (switching a [`Method::Paper`] config to [`Method::Fitted`]
    /// with default settings; refused on a grid that would be tiled, as
    /// [`Self::with_max_error`]).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for 0.
    pub fn with_bytes(mut self, n: usize) -> Result<Self> {
        self.range_fraction = None;
        self.bytes = Some(n);
        if self.method == Method::Paper {
            self.method = Method::Fitted(FitParams::default());
        }
        self.checked()
    }
    /// Sets the method.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for [`Method::Paper`] while an error bound or a byte
    /// budget is set (the paper's format has no correction layer, its loop no budget).
    pub fn with_method(mut self, method: Method) -> Result<Self> {
        if !matches!(method, Method::Lattice(_)) {
            self.range_fraction = None;
        }
        self.method = method;
        self.checked()
    }
    /// Sets the error bound (switching a [`Method::Paper`] config to [`Method::Fitted`]
    /// with default settings; the fitted method does not tile, so on a grid that would be
    /// tiled it is refused: take [`Method::Lattice`] there).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `e` is finite and >= 0.
    pub fn with_max_error(mut self, e: f64) -> Result<Self> {
        self.range_fraction = None;
        self.max_error = Some(e);
        if self.method == Method::Paper {
            self.method = Method::Fitted(FitParams::default());
        }
        self.checked()
    }
    /// Drops the error bound.
    pub fn without_max_error(mut self) -> Self {
        self.max_error = None;
        self
    }
    /// Checks every field against its allowed range: the one place of these rules.
    pub(crate) fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::config(format!(
                    "{name} must be finite and > 0 (was {v})"
                )))
            }
        };
        positive("r", self.r)?;
        if let Some(m) = self.stop.max_rms {
            if !(m.is_finite() && m >= 0.0) {
                return Err(Error::config(format!(
                    "max_rms must be finite and >= 0 (was {m})"
                )));
            }
        }
        if let Some(r) = self.stop.rel_rms {
            positive("rel_rms", r)?;
        }
        if let Some(z) = self.z_step {
            positive("z_step", z)?;
        }
        if self.initial_points == 0 {
            return Err(Error::config("initial_points must be >= 1 (was 0)"));
        }
        if let InitialSelection::LevelSets { slice: Some(h) } = self.initial {
            positive("lsc slice", h)?;
        }
        if self.per_iteration == 0 {
            return Err(Error::config("per_iteration must be >= 1 (was 0)"));
        }
        if let LoopSolves::Windowed {
            window,
            exact_every,
        } = self.solves
        {
            if window < 5 || exact_every == 0 {
                return Err(Error::config(format!(
                    "windowed solves need window >= 5 and exact_every >= 1 (were {window}, {exact_every})"
                )));
            }
        }
        if let Tiles::Always(t) = self.tiles {
            t.validate()?;
        }
        if self.stop.points == Some(0) {
            return Err(Error::config("points must be >= 1 (was 0)"));
        }
        match self.method {
            Method::Fitted(f) => f.validate()?,
            Method::Lattice(l) => self.validate_lattice(&l)?,
            Method::Paper => {}
        }
        if let Some(e) = self.max_error {
            if !(e.is_finite() && e >= 0.0) {
                return Err(Error::config(format!(
                    "max_error must be finite and >= 0 (was {e})"
                )));
            }
            if self.method == Method::Paper {
                return Err(Error::config(
                    "max_error needs the fitted or lattice method (the paper's format has no correction layer)",
                ));
            }
        }
        if let Some(n) = self.bytes {
            if self.method == Method::Paper {
                return Err(Error::config(
                    "a byte budget needs the fitted or lattice method",
                ));
            }
            if n == 0 {
                return Err(Error::config("the byte budget must be > 0"));
            }
        }
        Ok(())
    }

    /// The rules of [`Method::Lattice`]: its settings, the stopping rules it honours, and
    /// one choice of the lattice and the file at a time.
    fn validate_lattice(&self, l: &LatticeParams) -> Result<()> {
        l.validate()?;
        let stop = self.stop;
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
