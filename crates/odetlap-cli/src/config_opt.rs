//! The compression flags and their one translation into a library `CompressConfig`.

use clap::Args;
use odetlap::research::{FitParams, InitialSelection, LoopSolves, PointScheme};
use odetlap::{CompressConfig, LatticeParams, Method, Tiles, Tiling};

/// Flags that shape the compression (with no method, rule, bound or budget: the lattice
/// method within 1% of the elevation range; `--method paper` alone: the paper's Table 2).
#[derive(Args, Debug, Clone)]
pub struct ConfigOpt {
    /// Guarantee: every valid cell of the decoded grid within E of the original (a
    /// correction layer is added and the file is decoded and checked before it is
    /// written) [default without --bytes, --method or a stopping rule: 1% of the
    /// elevation range].
    #[arg(long, value_name = "E", allow_negative_numbers = true)]
    pub max_error: Option<f64>,
    /// `lattice`: block-centred lattices fitted and solved in the DCT domain, any grid,
    /// tiled past 1024 cells a side: the `.odtl` format 1.0. Research, written in a
    /// research container that only this tool reads (not the `.odtl` format): `paper`,
    /// the published method; `fitted`, a lattice plus extra points with least-squares
    /// values, range coded (not tiled).
    /// [default: `lattice` with --max-error, --bytes, --lattice or --value-step, with
    /// --max-rms unless a rule or a setting of the paper's loop comes with it, or with no
    /// flag at all (within 1% of the elevation range); `fitted` with --extras or
    /// --rounds; else `paper`]
    #[arg(long, value_enum)]
    pub method: Option<MethodOpt>,
    /// Tiles: `auto` (lattice method: grids over 1024 cells a side in tiles of at most
    /// 1024; paper method: for grids over 512 cells a side, 256-cell tiles with 32-cell
    /// margins when a point budget is shared between them, 64-cell tiles with 8-cell
    /// margins when each stops on its own: --max-rms, --rel-rms or --iters without
    /// --points, or --max-error with --method fitted), `off`, or `SIZE[,MARGIN]` (margin
    /// default SIZE/8 for the paper's method; lattice tiles have no margin). The fitted
    /// method is never tiled (refused on a grid that would be).
    #[arg(long, value_name = "auto|off|SIZE[,MARGIN]", default_value = "auto", value_parser = parse_tiles)]
    pub tiles: TilesArg,
    /// Stop once this many points are stored (lattice method: the finest lattice with at
    /// most N nodes) [default: 1000 when no other stopping rule is given (paper method)].
    #[arg(long, value_name = "N")]
    pub points: Option<usize>,
    /// Stop once the RMS error is at most M (grid units, metres for DEMs); lattice method:
    /// the smallest file found whose RMS error is at most M (with --max-error, within
    /// that bound too).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub max_rms: Option<f64>,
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
    /// Smoothness weight R of the Laplacian equations.
    #[arg(
        long = "r",
        value_name = "R",
        default_value_t = 0.01,
        allow_negative_numbers = true
    )]
    pub r: f64,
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
    /// Fitted and lattice methods: cells between lattice lines (odd for the lattice
    /// method) [default: searched under --bytes or --max-error (the fitted method's extra
    /// points then scaled to a tenth of the lattice), else 6 (fitted) or 5 (lattice)].
    #[arg(long, value_name = "CELLS")]
    pub lattice: Option<f64>,
    /// Fitted method: extra points where the error is largest [default: 400, or a tenth
    /// of the lattice when the spacing is searched].
    #[arg(long, value_name = "N")]
    pub extras: Option<usize>,
    /// Fitted method: rounds in which the extra points are added [default: 2].
    #[arg(long, value_name = "N")]
    pub rounds: Option<usize>,
    /// Fitted and lattice methods: quantisation step of the fitted values (grid units)
    /// [default: searched under --max-error or --bytes (lattice), else twice the RMS
    /// error of the fitted surface].
    #[arg(long, value_name = "STEP", allow_negative_numbers = true)]
    pub value_step: Option<f64>,
    /// Lattice method: base quantisation step of a detail layer, wavelet coefficients of
    /// what the lattice leaves (grid units) [default: searched under --bytes or
    /// --max-rms, else none].
    #[arg(long, value_name = "STEP", allow_negative_numbers = true)]
    pub detail_step: Option<f64>,
}

/// How points are chosen and stored.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq)]
pub enum MethodOpt {
    /// The paper's method.
    Paper,
    /// Lattice plus extra points, fitted values, range coding.
    Fitted,
    /// Block-centred lattices, values fitted and solved in the DCT domain (any grid;
    /// large ones in tiles).
    Lattice,
}

/// `--tiles` as given: the margin is the method's default when it is not given.
#[derive(Clone, Copy, Debug)]
pub enum TilesArg {
    /// `auto`.
    Auto,
    /// `off`.
    Off,
    /// `SIZE[,MARGIN]`, checked by the library when the configuration is built.
    Sized { size: usize, margin: Option<usize> },
}

impl TilesArg {
    /// The tiles for `method`: without a margin given, lattice tiles get none, the
    /// paper's a eighth of the size.
    fn for_method(self, method: MethodOpt) -> odetlap::Result<Tiles> {
        Ok(match self {
            TilesArg::Auto => Tiles::Auto,
            TilesArg::Off => Tiles::Never,
            TilesArg::Sized { size, margin } => {
                let default = if method == MethodOpt::Lattice {
                    0
                } else {
                    size / 8
                };
                Tiles::Always(Tiling::new(size, margin.unwrap_or(default))?)
            }
        })
    }
}

fn parse_tiles(s: &str) -> Result<TilesArg, String> {
    match s {
        "auto" => return Ok(TilesArg::Auto),
        "off" => return Ok(TilesArg::Off),
        _ => {}
    }
    let bad = || format!("expected auto, off or SIZE[,MARGIN], got {s:?}");
    let mut parts = s.split(',');
    let size: usize = parts
        .next()
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(bad)?;
    let margin: Option<usize> = match parts.next() {
        Some(m) => Some(m.trim().parse().map_err(|_| bad())?),
        None => None,
    };
    if parts.next().is_some() {
        return Err(bad());
    }
    // The library checks the sizes, with a one-line error.
    Ok(TilesArg::Sized { size, margin })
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
            || self.rel_rms.is_some()
            || self.iters.is_some()
            || !self.paper_settings().is_empty();
        match self.method {
            Some(m) => Some(m),
            None if self.extras.is_some() || self.rounds.is_some() => Some(MethodOpt::Fitted),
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
            (self.init.is_some(), "--init"),
            (self.lsc_slice.is_some(), "--lsc-slice"),
            (self.initial.is_some(), "--initial"),
            (self.per_iter.is_some(), "--per-iter"),
            (self.forbidden.is_some(), "--forbidden"),
            (self.z_step.is_some(), "--z-step"),
            (self.scheme.is_some(), "--scheme"),
            (self.solves.is_some(), "--solves"),
        ]
        .into_iter()
        .filter_map(|(given, name)| given.then_some(name))
        .collect()
    }

    /// The method the flags ask for (the paper's when none is asked for).
    fn method(&self, bytes: Option<usize>) -> MethodOpt {
        self.asked_method(bytes).unwrap_or(MethodOpt::Paper)
    }

    /// The configuration `compress` runs on `grid`: [`Self::to_config_with`], or, when no
    /// flag asks for a method, a rule, a bound or a budget, the library's default target
    /// (the lattice method within [`odetlap::Config::DEFAULT_RANGE_FRACTION`] of the
    /// grid's elevation range). Returns the default bound when it was taken.
    pub fn to_config_for(
        &self,
        bytes: Option<usize>,
        grid: &odetlap::Grid,
    ) -> odetlap::Result<(CompressConfig, Option<f64>)> {
        let c = self.to_config_with(bytes)?;
        let asked = self.asked_method(bytes);
        if asked == Some(MethodOpt::Fitted) && c.tiling(grid.rows(), grid.cols()).is_some() {
            // The library would code the tiles with the paper's points: refused rather
            // than the fitted settings dropped.
            return Err(odetlap::Error::InvalidConfig(
                "the fitted method does not tile: on a grid over 512 cells a side take \
                 --method lattice (tiled) or --tiles off"
                    .into(),
            ));
        }
        if self.detail_step.is_some() && asked != Some(MethodOpt::Lattice) {
            return Err(odetlap::Error::InvalidConfig(
                "--detail-step is the lattice method's: drop --method or the other method's flags"
                    .into(),
            ));
        }
        if asked == Some(MethodOpt::Lattice) {
            let dropped = self.paper_settings();
            if !dropped.is_empty() {
                // Refused rather than ignored.
                return Err(odetlap::Error::InvalidConfig(format!(
                    "{} set the paper's loop, which the lattice method does not run: add \
                     --method paper or drop them",
                    dropped.join(", ")
                )));
            }
        }
        if asked.is_some() {
            return Ok((c, None));
        }
        let default = odetlap::Config::default().detailed(grid)?;
        let bound = default.max_error();
        let mut c = c
            .with_tiles(self.tiles.for_method(MethodOpt::Lattice)?)?
            .with_method(default.method())?;
        if let Some(e) = bound {
            c = c.with_max_error(e)?;
        }
        Ok((c, bound))
    }

    /// The library configuration these flags ask for, with a byte budget `bytes` when
    /// given (`compress --bytes`; a value out of range is refused by the library's setters).
    pub fn to_config_with(&self, bytes: Option<usize>) -> odetlap::Result<CompressConfig> {
        let mut c = CompressConfig::paper()
            .with_initial_points(self.initial.unwrap_or(100))?
            .with_per_iteration(self.per_iter.unwrap_or(10))?
            .with_forbidden_zone(self.forbidden.unwrap_or(5))
            .with_r(self.r)?
            .with_seed(self.seed)
            .with_initial(match self.init.unwrap_or(Init::Random) {
                Init::Random => InitialSelection::Random,
                Init::Tin => InitialSelection::Tin,
                Init::TinBfs => InitialSelection::TinBreadthFirst,
                Init::Vix => InitialSelection::Visibility,
                Init::Lsc => InitialSelection::LevelSets {
                    slice: self.lsc_slice,
                },
                Init::Grid => InitialSelection::Lattice,
            })?
            .with_scheme(
                PointScheme::from_number(self.scheme.unwrap_or(3)).expect("clap checks the range"),
            );
        if let Some(n) = self.points {
            c = c.with_points(n)?;
        }
        if let Some(m) = self.max_rms {
            c = c.with_max_rms(m)?;
        }
        if let Some(r) = self.rel_rms {
            c = c.with_rel_rms(r)?;
        }
        if let Some(n) = self.iters {
            c = c.with_iterations(n);
        }
        if let Some(z) = self.z_step {
            c = c.with_z_step(z)?;
        }
        let method = self.method(bytes);
        c = c.with_tiles(self.tiles.for_method(method)?)?;
        if method == MethodOpt::Lattice {
            let mut l = LatticeParams::default();
            if let Some(s) = self.lattice {
                // The library refuses even spacings; a fraction is refused here.
                if !(s.fract() == 0.0 && s >= 0.0) {
                    return Err(odetlap::Error::InvalidConfig(format!(
                        "lattice spacing must be a whole odd number of cells (was {s})"
                    )));
                }
                l = l.with_spacing(s as usize)?;
            }
            if let Some(q) = self.value_step {
                l = l.with_value_step(q)?;
            }
            if let Some(d) = self.detail_step {
                l = l.with_detail_step(d)?;
            }
            c = c.with_method(Method::Lattice(l))?;
        } else if method == MethodOpt::Fitted {
            let mut f = FitParams::default();
            // Extra points of 0 first, so `--extras 0 --rounds 0` is not refused on the
            // way.
            if self.extras == Some(0) {
                f = f.with_extras(0)?;
            }
            if let Some(n) = self.rounds {
                f = f.with_rounds(n)?;
            }
            if let Some(n) = self.extras {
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
        if let Some(Solves::Windowed) = self.solves {
            c = c.with_solves(LoopSolves::Windowed {
                window: self.window,
                exact_every: self.exact_every,
            })?;
        }
        Ok(c)
    }
}
