//! The research methods' flags (the `research` feature): `--method paper|fitted`, the
//! paper's loop, the fitted method's extra points; and their translation.

use super::{ConfigOpt, MethodOpt};
use clap::Args;
use odetlap::research::{FitParams, InitialSelection, LoopSolves, PointScheme};
use odetlap::{CompressConfig, Method};

/// Flags of the research methods.
#[derive(Args, Debug, Clone)]
pub struct ResearchOpt {
    /// Stop once RMS / (RMS of the first approximation) is at most r.
    #[arg(long, value_name = "r", allow_negative_numbers = true)]
    pub rel_rms: Option<f64>,
    /// Stop after N refinement iterations (0: the first approximation only).
    #[arg(long, value_name = "N")]
    pub iters: Option<usize>,
    /// How the initial points are chosen (paper method) [default: random].
    #[arg(long, value_enum)]
    pub init: Option<Init>,
    /// Slice height of --init lsc (grid units) [default: a twentieth of the elevation range].
    #[arg(long, value_name = "H", allow_negative_numbers = true)]
    pub lsc_slice: Option<f64>,
    /// Number of initial points (paper method) [default: 100].
    #[arg(long, value_name = "N")]
    pub initial: Option<usize>,
    /// Points added per refinement iteration (paper method) [default: 10].
    #[arg(long, value_name = "K")]
    pub per_iter: Option<usize>,
    /// Forbidden zone: Chebyshev radius around points added in the same iteration (0:
    /// off; paper method) [default: 5].
    #[arg(long, value_name = "F")]
    pub forbidden: Option<usize>,
    /// Seed of the random initial selection.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Quantisation step of the stored elevations [default: 1 for integer rasters, 0.01 for float].
    #[arg(long, value_name = "STEP", allow_negative_numbers = true)]
    pub z_step: Option<f64>,
    /// Point coding scheme of the paper's section 5 (1 to 5) [default: 3].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=5))]
    pub scheme: Option<u8>,
    /// Solves between refinement iterations: exact global solves, or re-solves of a
    /// --window around each new point with an exact solve every --exact-every iterations.
    /// [default: exact]
    #[arg(long, value_enum)]
    pub solves: Option<Solves>,
    /// Window side of --solves windowed, in cells.
    #[arg(long, value_name = "CELLS", default_value_t = 41)]
    pub window: usize,
    /// Exact solve every N iterations with --solves windowed.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub exact_every: usize,
    /// Fitted method: extra points where the error is largest [default: 400, or a tenth
    /// of the lattice when the spacing is searched].
    #[arg(long, value_name = "N")]
    pub extras: Option<usize>,
    /// Fitted method: rounds in which the extra points are added [default: 2].
    #[arg(long, value_name = "N")]
    pub rounds: Option<usize>,
}

/// How the refinement loop solves.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Solves {
    /// An exact global solve after every iteration.
    Exact,
    /// Local re-solves around the new points, exact every few iterations.
    Windowed,
}

/// Initial point selection strategies (paper 4.1).
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum Init {
    /// Uniformly random valid cells (seeded).
    Random,
    /// Greedy TIN insertion: corners, then the worst cell of all triangles.
    Tin,
    /// TIN insertion breadth first: the oldest triangle's worst cell.
    TinBfs,
    /// Visibility index: cells that see little of their neighbourhood are likelier.
    Vix,
    /// Level-set components: elevation slices, favouring the extremes and every component.
    Lsc,
    /// A regular lattice reaching the borders.
    Grid,
}

impl ConfigOpt {
    /// The method the flags ask for, with a byte budget `bytes` when there is one; `None`
    /// when no flag asks for one (no method, no stopping rule, bound or budget, no
    /// setting of one method): `compress` then takes the default target.
    fn asked_method(&self, bytes: Option<usize>) -> Option<MethodOpt> {
        let paper = self.points.is_some()
            || self.research.rel_rms.is_some()
            || self.research.iters.is_some()
            || !self.paper_settings().is_empty();
        match self.method {
            Some(m) => Some(m),
            None if self.research.extras.is_some() || self.research.rounds.is_some() => {
                Some(MethodOpt::Fitted)
            }
            None if self.max_error.is_some()
                || bytes.is_some()
                || self.lattice.is_some()
                || self.value_step.is_some()
                || self.detail_step.is_some() =>
            {
                Some(MethodOpt::Lattice)
            }
            // An RMS target is the lattice method's unless a setting or another rule of
            // the paper's loop comes with it.
            None if paper => Some(MethodOpt::Paper),
            None if self.max_rms.is_some() => Some(MethodOpt::Lattice),
            None => None,
        }
    }

    /// The flags given that only the paper's loop reads.
    fn paper_settings(&self) -> Vec<&'static str> {
        [
            (self.research.init.is_some(), "--init"),
            (self.research.lsc_slice.is_some(), "--lsc-slice"),
            (self.research.initial.is_some(), "--initial"),
            (self.research.per_iter.is_some(), "--per-iter"),
            (self.research.forbidden.is_some(), "--forbidden"),
            (self.research.z_step.is_some(), "--z-step"),
            (self.research.scheme.is_some(), "--scheme"),
            (self.research.solves.is_some(), "--solves"),
        ]
        .into_iter()
        .filter_map(|(given, name)| given.then_some(name))
        .collect()
    }

    /// The method the flags ask for (the paper's when none is asked for).
    fn method(&self, bytes: Option<usize>) -> MethodOpt {
        self.asked_method(bytes).unwrap_or(MethodOpt::Paper)
    }

    /// The configuration of a research method when the flags ask for one (`None`: the
    /// lattice method's, or the default target).
    pub(super) fn research_config_for(
        &self,
        bytes: Option<usize>,
        grid: &odetlap::Grid,
    ) -> odetlap::Result<Option<CompressConfig>> {
        let asked = self.asked_method(bytes);
        if asked == Some(MethodOpt::Fitted) {
            let c = self.research_build(bytes)?;
            if c.tiling(grid.rows(), grid.cols()).is_some() {
                // The library would code the tiles with the paper's points: refused
                // rather than the fitted settings dropped.
                return Err(odetlap::Error::InvalidConfig(
                    "the fitted method does not tile: on a grid over 512 cells a side take \
                     --method lattice (tiled) or --tiles off"
                        .into(),
                ));
            }
        }
        if self.detail_step.is_some() && asked.is_some() && asked != Some(MethodOpt::Lattice) {
            return Err(odetlap::Error::InvalidConfig(
                "--detail-step is the lattice method's: drop --method or the other method's flags"
                    .into(),
            ));
        }
        match asked {
            Some(MethodOpt::Lattice) => {
                if self.research.rel_rms.is_some() || self.research.iters.is_some() {
                    return Err(odetlap::Error::InvalidConfig(
                        "the lattice method stops on an error bound, a byte budget, an RMS \
                         error or a point count, not on a relative RMS or iterations"
                            .into(),
                    ));
                }
                let dropped = self.paper_settings();
                if !dropped.is_empty() {
                    // Refused rather than ignored.
                    return Err(odetlap::Error::InvalidConfig(format!(
                        "{} set the paper's loop, which the lattice method does not run: add \
                         --method paper or drop them",
                        dropped.join(", ")
                    )));
                }
                Ok(None)
            }
            Some(_) => Ok(Some(self.research_build(bytes)?)),
            None => Ok(None),
        }
    }

    /// The configuration of a research method when the flags ask for one, or when none
    /// asks for any (the paper's Table 2, for `bench` and `experiment`); `None` for the
    /// lattice method.
    pub(super) fn research_config_with(
        &self,
        bytes: Option<usize>,
    ) -> odetlap::Result<Option<CompressConfig>> {
        if self.method(bytes) == MethodOpt::Lattice {
            return Ok(None);
        }
        Ok(Some(self.research_build(bytes)?))
    }

    /// The research method's configuration these flags ask for, with a byte budget
    /// `bytes` when given (a value out of range is refused by the library's setters).
    fn research_build(&self, bytes: Option<usize>) -> odetlap::Result<CompressConfig> {
        let mut c = CompressConfig::paper()
            .with_initial_points(self.research.initial.unwrap_or(100))?
            .with_per_iteration(self.research.per_iter.unwrap_or(10))?
            .with_forbidden_zone(self.research.forbidden.unwrap_or(5))
            .with_r(self.r)?
            .with_seed(self.research.seed)
            .with_initial(match self.research.init.unwrap_or(Init::Random) {
                Init::Random => InitialSelection::Random,
                Init::Tin => InitialSelection::Tin,
                Init::TinBfs => InitialSelection::TinBreadthFirst,
                Init::Vix => InitialSelection::Visibility,
                Init::Lsc => InitialSelection::LevelSets {
                    slice: self.research.lsc_slice,
                },
                Init::Grid => InitialSelection::Lattice,
            })?
            .with_scheme(
                PointScheme::from_number(self.research.scheme.unwrap_or(3))
                    .expect("clap checks the range"),
            );
        if let Some(n) = self.points {
            c = c.with_points(n)?;
        }
        if let Some(m) = self.max_rms {
            c = c.with_max_rms(m)?;
        }
        if let Some(r) = self.research.rel_rms {
            c = c.with_rel_rms(r)?;
        }
        if let Some(n) = self.research.iters {
            c = c.with_iterations(n);
        }
        if let Some(z) = self.research.z_step {
            c = c.with_z_step(z)?;
        }
        let method = self.method(bytes);
        c = c.with_tiles(self.tiles.for_method(method)?)?;
        if method == MethodOpt::Fitted {
            let mut f = FitParams::default();
            // Extra points of 0 first, so `--extras 0 --rounds 0` is not refused on the
            // way.
            if self.research.extras == Some(0) {
                f = f.with_extras(0)?;
            }
            if let Some(n) = self.research.rounds {
                f = f.with_rounds(n)?;
            }
            if let Some(n) = self.research.extras {
                f = f.with_extras(n)?;
            }
            if let Some(s) = self.lattice {
                f = f.with_spacing(s)?;
            }
            if let Some(q) = self.value_step {
                f = f.with_value_step(q)?;
            }
            c = c.with_method(Method::Fitted(f))?;
        }
        if method == MethodOpt::Paper {
            // The library's setters would switch a paper configuration to the fitted
            // method; asked for by name, it is refused instead.
            if let Some(flag) = [
                (self.max_error.is_some(), "--max-error"),
                (bytes.is_some(), "--bytes"),
            ]
            .into_iter()
            .find_map(|(given, flag)| given.then_some(flag))
            {
                return Err(odetlap::Error::InvalidConfig(format!(
                    "{flag} needs --method lattice or fitted (the paper's format has no \
                     correction layer and its loop no byte budget)"
                )));
            }
        }
        if let Some(e) = self.max_error {
            c = c.with_max_error(e)?;
        }
        if let Some(n) = bytes {
            c = c.with_bytes(n)?;
        }
        if let Some(Solves::Windowed) = self.research.solves {
            c = c.with_solves(LoopSolves::Windowed {
                window: self.research.window,
                exact_every: self.research.exact_every,
            })?;
        }
        self.with_tags(c)
    }
}
