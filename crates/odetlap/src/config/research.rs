//! The research methods' settings (the `research` feature): the paper's initial
//! selection, loop solves and point schemes, the fitted method's parameters.

use super::values::check_value_step;
use crate::error::{Error, Result};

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

/// Settings of [`Method::Fitted`](crate::Method::Fitted).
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

/// A sort/prediction scheme for the point set (paper section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum PointScheme {
    /// 1: sort on {x, y}; no prediction.
    XySorted,
    /// 2: sort on {x, y}; predict z.
    XySortedDeltaZ,
    /// 3: sort on {x, y}; predict {x, y} and z (the default).
    #[default]
    XySortedDeltaXyz,
    /// 4: sort on z; predict z.
    ZSortedDeltaZ,
    /// 5: sort on z; predict {x, y} and z.
    ZSortedDeltaXyz,
}

impl PointScheme {
    /// All schemes, by number.
    pub const ALL: [PointScheme; 5] = [
        PointScheme::XySorted,
        PointScheme::XySortedDeltaZ,
        PointScheme::XySortedDeltaXyz,
        PointScheme::ZSortedDeltaZ,
        PointScheme::ZSortedDeltaXyz,
    ];

    /// The scheme's number in the paper (1 to 5), also its header code.
    pub fn number(self) -> u8 {
        match self {
            PointScheme::XySorted => 1,
            PointScheme::XySortedDeltaZ => 2,
            PointScheme::XySortedDeltaXyz => 3,
            PointScheme::ZSortedDeltaZ => 4,
            PointScheme::ZSortedDeltaXyz => 5,
        }
    }

    /// The scheme with paper number `n`.
    pub fn from_number(n: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.number() == n)
    }

    pub(crate) fn sort_on_z(self) -> bool {
        matches!(
            self,
            PointScheme::ZSortedDeltaZ | PointScheme::ZSortedDeltaXyz
        )
    }
    pub(crate) fn delta_xy(self) -> bool {
        matches!(
            self,
            PointScheme::XySortedDeltaXyz | PointScheme::ZSortedDeltaXyz
        )
    }
    pub(crate) fn delta_z(self) -> bool {
        self != PointScheme::XySorted
    }
}
