//! The compression flags and their one translation into a library `CompressConfig`.

use clap::Args;
use odetlap::{
    CompressConfig, FitParams, InitialSelection, LatticeParams, LoopSolves, Method, PointScheme,
    Tiles, Tiling,
};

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
    /// `paper`: the published method (format 1, or 4 tiled). `fitted`: a lattice plus
    /// extra points with least-squares values, range coded (format 3; not tiled).
    /// `lattice`: block-centred lattices fitted and solved in the DCT domain, any grid,
    /// tiled past 1024 cells a side (format 6). [default: `lattice` with --max-error,
    /// --bytes, --lattice or --value-step, with --max-rms unless a rule or a setting of
    /// the paper's loop comes with it, or with no flag at all (within 1% of the elevation
    /// range); `fitted` with --extras or --rounds; else `paper`]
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
pub struct TilesArg {
    tiles: Tiles,
    margin_given: bool,
}

impl TilesArg {
    /// The tiles for `method`: without a margin given, lattice tiles get none.
    fn for_method(self, method: MethodOpt) -> Tiles {
        match self.tiles {
            Tiles::Always(t) if method == MethodOpt::Lattice && !self.margin_given => {
                Tiles::Always(Tiling { margin: 0, ..t })
            }
            t => t,
        }
    }
}

fn parse_tiles(s: &str) -> Result<TilesArg, String> {
    let plain = |tiles| {
        Ok(TilesArg {
            tiles,
            margin_given: false,
        })
    };
    match s {
        "auto" => return plain(Tiles::Auto),
        "off" => return plain(Tiles::Never),
        _ => {}
    }
    let bad = || format!("expected auto, off or SIZE[,MARGIN], got {s:?}");
    let mut parts = s.split(',');
    let size: usize = parts
        .next()
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(bad)?;
    let given = parts.next();
    let margin: usize = match given {
        Some(m) => m.trim().parse().map_err(|_| bad())?,
        None => size / 8,
    };
    if parts.next().is_some() {
        return Err(bad());
    }
    // The library checks the sizes, with a one-line error.
    Ok(TilesArg {
        tiles: Tiles::Always(Tiling { size, margin }),
        margin_given: given.is_some(),
    })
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
    /// The library configuration these flags ask for (validated by the library).
    pub fn to_config(&self) -> CompressConfig {
        self.to_config_with(None)
    }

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
        let mut c = self.to_config_with(bytes);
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
        c.method = default.method;
        c.max_error = default.max_error;
        c.tiles = self.tiles.for_method(MethodOpt::Lattice);
        Ok((c, default.max_error))
    }

    /// [`Self::to_config`] with a byte budget (`compress --bytes`).
    pub fn to_config_with(&self, bytes: Option<usize>) -> CompressConfig {
        let mut c = CompressConfig::default()
            .with_initial_points(self.initial.unwrap_or(100))
            .with_per_iteration(self.per_iter.unwrap_or(10))
            .with_forbidden_zone(self.forbidden.unwrap_or(5))
            .with_r(self.r)
            .with_seed(self.seed);
        c.initial = match self.init.unwrap_or(Init::Random) {
            Init::Random => InitialSelection::Random,
            Init::Tin => InitialSelection::Tin,
            Init::TinBfs => InitialSelection::TinBreadthFirst,
            Init::Vix => InitialSelection::Visibility,
            Init::Lsc => InitialSelection::LevelSets {
                slice: self.lsc_slice,
            },
            Init::Grid => InitialSelection::Lattice,
        };
        c.stop.points = self.points;
        c.stop.max_rms = self.max_rms;
        c.stop.rel_rms = self.rel_rms;
        c.stop.iterations = self.iters;
        c.z_step = self.z_step;
        c.scheme =
            PointScheme::from_number(self.scheme.unwrap_or(3)).expect("clap checks the range");
        let method = self.method(bytes);
        c = c.with_tiles(self.tiles.for_method(method));
        if method == MethodOpt::Lattice {
            let mut l = LatticeParams::default();
            if let Some(s) = self.lattice {
                // The library refuses even spacings; a fraction is refused here.
                l = l.with_spacing(if s.fract() == 0.0 && s >= 0.0 {
                    s as usize
                } else {
                    0
                });
            }
            if let Some(q) = self.value_step {
                l = l.with_value_step(q);
            }
            if let Some(d) = self.detail_step {
                l = l.with_detail_step(d);
            }
            c = c.with_method(Method::Lattice(l));
        } else if method == MethodOpt::Fitted {
            let mut f = FitParams::default();
            if let Some(n) = self.extras {
                f = f.with_extras(n);
            }
            if let Some(n) = self.rounds {
                f = f.with_rounds(n);
            }
            if let Some(s) = self.lattice {
                f = f.with_spacing(s);
            }
            if let Some(q) = self.value_step {
                f = f.with_value_step(q);
            }
            c = c.with_method(Method::Fitted(f));
        }
        c.max_error = self.max_error;
        c.bytes = bytes;
        c = c.with_solves(match self.solves.unwrap_or(Solves::Exact) {
            Solves::Exact => LoopSolves::Exact,
            Solves::Windowed => LoopSolves::Windowed {
                window: self.window,
                exact_every: self.exact_every,
            },
        });
        c
    }
}
