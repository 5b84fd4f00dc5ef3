//! The compression flags and their one translation into a library `CompressConfig`.
//!
//! A build with the `research` feature adds the research methods' flags
//! (`research::ResearchOpt`: `--method paper|fitted`, the paper's loop); without it
//! every flag is the lattice method's and every file is `.odtl` format 1.

#[cfg(feature = "research")]
mod research;

use clap::Args;
use odetlap::{CompressConfig, LatticeParams, Method, Tiles, Tiling};

/// Flags that shape the compression (with no target, the lattice method within 1% of the
/// elevation range).
#[derive(Args, Debug, Clone)]
pub struct ConfigOpt {
    /// Guarantee: every valid cell of the decoded grid within E of the original (a
    /// correction layer is added and the file is decoded and checked before it is
    /// written) [default without --bytes, --max-rms or --points: 1% of the elevation
    /// range].
    #[arg(long, value_name = "E", allow_negative_numbers = true)]
    pub max_error: Option<f64>,
    /// The method: `lattice`, block-centred lattices fitted and solved in the DCT domain,
    /// any grid, tiled past 1024 cells a side: the `.odtl` format 1.0 (the only method of
    /// this build unless it has the `research` feature, which adds `paper` and `fitted`,
    /// written in a research container that only such a build reads) [default: lattice].
    #[arg(long, value_enum)]
    pub method: Option<MethodOpt>,
    /// Tiles: `auto` (grids over 1024 cells a side in even tiles of at most 1024), `off`,
    /// or `SIZE` (the research build's paper method: `SIZE[,MARGIN]`, margin default
    /// SIZE/8).
    #[arg(long, value_name = "auto|off|SIZE", default_value = "auto", value_parser = parse_tiles)]
    pub tiles: TilesArg,
    /// The finest lattice with at most N nodes.
    #[arg(long, value_name = "N")]
    pub points: Option<usize>,
    /// The smallest file found whose RMS error is at most M (grid units, metres for
    /// DEMs; with --max-error, within that bound too).
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    pub max_rms: Option<f64>,
    /// Smoothness weight R of the Laplacian equations.
    #[arg(
        long = "r",
        value_name = "R",
        default_value_t = 0.01,
        allow_negative_numbers = true
    )]
    pub r: f64,
    /// Cells between lattice lines, odd [default: searched under --bytes, --max-rms or
    /// --max-error, else 5].
    #[arg(long, value_name = "CELLS")]
    pub lattice: Option<f64>,
    /// Quantisation step of the lattice's fitted values (grid units) [default: searched
    /// under --max-error, --bytes or --max-rms, else twice the RMS error of the fitted
    /// surface].
    #[arg(long, value_name = "STEP", allow_negative_numbers = true)]
    pub value_step: Option<f64>,
    /// Base quantisation step of a detail layer, wavelet coefficients of what the lattice
    /// leaves (grid units) [default: searched under --bytes or --max-rms, else none].
    #[arg(long, value_name = "STEP", allow_negative_numbers = true)]
    pub detail_step: Option<f64>,
    /// A tag of your own, KEY=VALUE, kept in the file's metadata (`info` shows it);
    /// repeat for more. Under --bytes the tags' bytes count against the budget.
    #[arg(long = "tag", value_name = "KEY=VALUE", value_parser = parse_tag)]
    pub tags: Vec<(String, String)>,
    /// How hard the search tries within an error bound: 1 (fastest) to 9 (smallest
    /// files); every level meets the bound and decodes alike (under --bytes or
    /// --max-rms every level runs the same search, for now).
    #[arg(long, value_name = "1-9", default_value_t = odetlap::CompressConfig::DEFAULT_EFFORT,
          value_parser = clap::value_parser!(u8).range(1..=9))]
    pub effort: u8,
    /// The research methods' flags.
    #[cfg(feature = "research")]
    #[command(flatten)]
    pub research: research::ResearchOpt,
}

/// The method.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq)]
pub enum MethodOpt {
    /// Block-centred lattices, values fitted and solved in the DCT domain (any grid;
    /// large ones in tiles): `.odtl` format 1.
    Lattice,
    /// Research: the paper's method.
    #[cfg(feature = "research")]
    Paper,
    /// Research: lattice plus extra points, fitted values, range coding.
    #[cfg(feature = "research")]
    Fitted,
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
    /// paper's an eighth of the size.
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

fn parse_tag(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
        _ => Err(format!("expected KEY=VALUE, got {s:?}")),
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

impl ConfigOpt {
    /// Whether a flag asks for a target or a setting of the lattice method (else
    /// `compress` takes the default target).
    fn lattice_asked(&self, bytes: Option<usize>) -> bool {
        self.method.is_some()
            || self.max_error.is_some()
            || bytes.is_some()
            || self.points.is_some()
            || self.max_rms.is_some()
            || self.lattice.is_some()
            || self.value_step.is_some()
            || self.detail_step.is_some()
    }

    /// The configuration `compress` runs on `grid`: the one the flags ask for, or, when no
    /// flag asks for a target or a setting, the library's default target (the lattice
    /// method within [`odetlap::Config::DEFAULT_RANGE_FRACTION`] of the grid's elevation
    /// range). Returns the default bound when it was taken.
    pub fn to_config_for(
        &self,
        bytes: Option<usize>,
        grid: &odetlap::Grid,
    ) -> odetlap::Result<(CompressConfig, Option<f64>)> {
        #[cfg(feature = "research")]
        if let Some(c) = self.research_config_for(bytes, grid)? {
            return Ok((c, None));
        }
        let c = self.lattice_config(bytes)?;
        if self.lattice_asked(bytes) {
            return Ok((c, None));
        }
        let default = odetlap::Config::default().detailed(grid)?;
        let bound = default.max_error();
        let c = match bound {
            Some(e) => c.with_max_error(e)?,
            None => c,
        };
        Ok((c, bound))
    }

    #[cfg(feature = "research")]
    /// The library configuration these flags ask for, with a byte budget `bytes` when
    /// given (`compress --bytes`; a value out of range is refused by the library's
    /// setters).
    pub fn to_config_with(&self, bytes: Option<usize>) -> odetlap::Result<CompressConfig> {
        #[cfg(feature = "research")]
        if let Some(c) = self.research_config_with(bytes)? {
            return Ok(c);
        }
        self.lattice_config(bytes)
    }

    /// The lattice method's configuration these flags ask for.
    fn lattice_config(&self, bytes: Option<usize>) -> odetlap::Result<CompressConfig> {
        let mut c = CompressConfig::lattice()
            .with_r(self.r)?
            .with_tiles(self.tiles.for_method(MethodOpt::Lattice)?)?
            .with_method(Method::Lattice(self.lattice_params()?))?;
        if let Some(n) = self.points {
            c = c.with_points(n)?;
        }
        if let Some(m) = self.max_rms {
            c = c.with_max_rms(m)?;
        }
        if let Some(e) = self.max_error {
            c = c.with_max_error(e)?;
        }
        if let Some(n) = bytes {
            c = c.with_bytes(n)?;
        }
        self.with_tags(c.with_effort(self.effort)?)
    }

    /// `c` with the `--tag`s.
    fn with_tags(&self, mut c: CompressConfig) -> odetlap::Result<CompressConfig> {
        for (k, v) in &self.tags {
            c = c.with_tag(k.clone(), v.clone())?;
        }
        Ok(c)
    }

    /// `--lattice`, `--value-step` and `--detail-step` as the lattice method's settings.
    fn lattice_params(&self) -> odetlap::Result<LatticeParams> {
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
        Ok(l)
    }
}
