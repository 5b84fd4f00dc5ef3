//! The lattice method's stages one at a time, for the criterion benches
//! (`--features bench`; not part of the API: names and signatures may change).
//!
//! [`Case::new`] runs a whole one-piece encode of a grid (a robust fit, the quantised
//! lattice and its surface, the correction layer within `e`, the container) and keeps
//! each stage's input, so each stage can be timed alone; [`DetailCase::new`] the same for
//! a detail layer (what the lattice leaves, as wavelet coefficients) and the curvature
//! limit of the surface it decodes to.

use crate::codec::{self, corrections, lattice::LatticeValues, DecodeLimits};
use crate::error::Result;
use crate::grid::Grid;
use crate::lattice::job::HUBER_ROUNDS;
use crate::lattice::{fit_robust, quantise, surface, Fitted};
use crate::meta::{RasterMeta, SampleType};

/// One grid's encode, stage by stage.
pub struct Case {
    grid: Grid,
    sample_type: SampleType,
    spacing: usize,
    step: f64,
    e: f64,
    fitted: Fitted,
    lattice: LatticeValues,
    z: Vec<f64>,
    layer: (f64, Vec<i64>),
    layer_bytes: Vec<u8>,
    void: Option<Vec<bool>>,
    file: Vec<u8>,
}

impl Case {
    /// `grid` as a lattice every `spacing` cells (odd) with values in steps of `step`,
    /// every valid cell within `e` (> 0).
    pub fn new(
        grid: Grid,
        sample_type: SampleType,
        spacing: usize,
        step: f64,
        e: f64,
    ) -> Result<Self> {
        let fitted = fit_robust(
            &grid,
            (spacing, spacing),
            0.01,
            Some((e / 2.0, HUBER_ROUNDS)),
        )?;
        let lattice = quantise(&fitted, step)?;
        let z = surface(&fitted.solver, &lattice, grid.rows(), grid.cols());
        let (layer, _) = crate::correction::bounded_surface(
            &grid,
            &z,
            sample_type,
            Some(e),
            crate::correction::Rule::Nearest,
        )?;
        let layer = layer.ok_or_else(|| crate::error::Error::config("no correction layer"))?;
        let void = Some(grid.void_mask()).filter(|m| m.iter().any(|&v| v));
        let layer_bytes = corrections::encode(
            layer.0,
            &layer.1,
            grid.cols(),
            void.as_deref(),
            &lattice,
            corrections::Model::Blocks,
        );
        let mut case = Self {
            grid,
            sample_type,
            spacing,
            step,
            e,
            fitted,
            lattice,
            z,
            layer,
            layer_bytes,
            void,
            file: Vec::new(),
        };
        case.file = case.write()?;
        Ok(case)
    }

    /// The robust fit of the lattice (the searches' Huber rounds at `e/2`, the voids and the
    /// overhang refilled).
    pub fn fit(&self) -> Result<usize> {
        let f = fit_robust(
            &self.grid,
            (self.spacing, self.spacing),
            0.01,
            Some((self.e / 2.0, HUBER_ROUNDS)),
        )?;
        Ok(f.values.len())
    }

    /// The quantised lattice and the surface it decodes to.
    pub fn surface(&self) -> Result<usize> {
        let l = quantise(&self.fitted, self.step)?;
        Ok(surface(&self.fitted.solver, &l, self.grid.rows(), self.grid.cols()).len())
    }

    /// The correction layer's multiples (every valid cell within `e` of the surface plus
    /// its correction).
    pub fn bound(&self) -> Result<usize> {
        let (layer, _) = crate::correction::bounded_surface(
            &self.grid,
            &self.z,
            self.sample_type,
            Some(self.e),
            crate::correction::Rule::Nearest,
        )?;
        Ok(layer.map_or(0, |l| l.1.len()))
    }

    /// The correction layer's range coding (model 3: mixed contexts, block flags).
    pub fn encode_layer(&self) -> usize {
        corrections::encode(
            self.layer.0,
            &self.layer.1,
            self.grid.cols(),
            self.void.as_deref(),
            &self.lattice,
            corrections::Model::Blocks,
        )
        .len()
    }

    /// Its decoding.
    pub fn decode_layer(&self) -> Result<usize> {
        let (_, k, _) = corrections::decode(
            &self.layer_bytes,
            self.grid.rows(),
            self.grid.cols(),
            self.void.as_deref(),
            &self.lattice,
        )?;
        Ok(k.len())
    }

    /// The container (format 8) around the lattice, the layer and the curvature limit.
    pub fn write(&self) -> Result<Vec<u8>> {
        let meta = RasterMeta::new(self.sample_type);
        codec::write(
            (self.grid.rows(), self.grid.cols()),
            0.01,
            &meta,
            self.void.as_deref(),
            codec::Content::Lattice(
                &self.lattice,
                None,
                Some((self.layer.0, &self.layer.1, corrections::Model::Blocks)),
                Some(crate::terrain::largest_curvature(&self.grid)),
            ),
        )
    }

    /// Parsing the container and its sections (no solve).
    pub fn read(&self) -> Result<usize> {
        Ok(codec::read(&self.file, &DecodeLimits::default())?
            .header
            .points)
    }

    /// The file [`Case::write`] makes.
    pub fn file(&self) -> &[u8] {
        &self.file
    }
}

/// `grid` (no voids) fitted as a lattice every `spacing` cells (odd), its values in
/// steps of `step`: the lattice's surface and what it leaves, the detail layer's input.
fn lattice_residual(grid: &Grid, spacing: usize, step: f64) -> Result<(Vec<f64>, Vec<f64>)> {
    let (rows, cols) = (grid.rows(), grid.cols());
    let fitted = fit_robust(grid, (spacing, spacing), 0.01, None)?;
    let lattice = quantise(&fitted, step)?;
    let z = surface(&fitted.solver, &lattice, rows, cols);
    let residual = grid.values().iter().zip(&z).map(|(g, z)| g - z).collect();
    Ok((z, residual))
}

/// One grid's detail layer, stage by stage: a lattice surface (values unquantised) and the
/// mixed coder's layer of what it leaves at a base step.
pub struct DetailCase {
    sample_type: SampleType,
    cols: usize,
    transform: codec::detail::Transform,
    delta: f64,
    payload: Vec<u8>,
    nonzero: usize,
    decoded: Vec<f64>,
    limit: f64,
}

impl DetailCase {
    /// `grid` (no voids) as a lattice every `spacing` cells (odd) and its detail layer at
    /// base step `delta` (> 0).
    pub fn new(grid: Grid, sample_type: SampleType, spacing: usize, delta: f64) -> Result<Self> {
        let (rows, cols) = (grid.rows(), grid.cols());
        if grid.valid_count() != rows * cols {
            return Err(crate::error::Error::config("a detail case holds no voids"));
        }
        let (z, residual) = lattice_residual(&grid, spacing, 1e-6)?;
        let transform = codec::detail::Transform::new(&residual, rows, cols);
        let (payload, q) = transform.encode(delta)?;
        let decoded: Vec<f64> = z
            .iter()
            .zip(transform.rebuild(&q, delta))
            .map(|(z, x)| z + x)
            .collect();
        Ok(Self {
            sample_type,
            cols,
            delta,
            nonzero: q.iter().filter(|&&v| v != 0).count(),
            payload,
            decoded,
            limit: crate::terrain::largest_curvature(&grid),
            transform,
        })
    }

    /// The coefficients the layer codes as nonzero, and its bytes.
    pub fn size(&self) -> (usize, usize) {
        (self.nonzero, self.payload.len())
    }

    /// The layer's quantisation and range coding (from the transform).
    pub fn encode(&self) -> Result<usize> {
        Ok(self.transform.encode(self.delta)?.0.len())
    }

    /// Its decoding: the range-coded coefficients and the inverse transform.
    pub fn decode(&self) -> Result<usize> {
        let rows = self.decoded.len() / self.cols;
        let x = codec::detail::decode(&self.payload, rows, self.cols)?;
        Ok(x.len())
    }

    /// The curvature limit (at the grid's largest curvature) of what the lattice and the
    /// layer decode to: the cells it moves.
    pub fn limit(&self) -> usize {
        let mut z = self.decoded.clone();
        crate::terrain::limit_curvature(&mut z, self.cols, self.sample_type, self.limit)
    }
}

/// The terrains (relief in metres and seed of [`crate::synthetic::fractal_terrain`],
/// 400 x 400 cells) and each detail layer's base step, learned in this order: steps of
/// 20 to 160 m, about 0.07 to 0.5 bits a cell on such terrain.
const PRIOR_TERRAINS: [(f64, u64, f64); 10] = [
    (400.0, 11, 40.0),
    (1600.0, 12, 160.0),
    (800.0, 13, 80.0),
    (1200.0, 14, 20.0),
    (600.0, 15, 80.0),
    (1000.0, 16, 40.0),
    (800.0, 17, 160.0),
    (500.0, 18, 20.0),
    (1400.0, 19, 80.0),
    (800.0, 20, 40.0),
];
/// Cells a side of each terrain.
const PRIOR_SIZE: usize = 400;
/// The lattice under each layer.
const PRIOR_SPACING: usize = 27;
/// The most bits seen a starting state counts (on the six tiles: 16 left the RMS
/// 0.2-0.7% higher at 1,500 to 10,000 bytes than 48; 128 and more no lower than 48).
const PRIOR_CAP: u16 = 48;

/// The starting states of the detail layer's primed run coder (`codec/detail_priors.bin`), learned again as the codec's table was: ten synthetic terrains
/// made in code (no DEM that a target is measured on, and the same table on any
/// machine), each as a lattice every 27 cells and the detail layer of what it leaves at
/// one base step, coded in turn by the run coder, each from the states the one before
/// left, every model's confidence capped at 48 bits seen between them.
/// `examples/train_priors.rs` writes the table; a test learns it again and compares.
/// (Windows of a real DEM, `srtmgl3_boulder_co.asc`, gave a little more on the six
/// tiles at 1,500 to 5,000 bytes, but that DEM is one of the targets under
/// `--max-error`: `docs/algorithm.md`, *What the models pay to learn*.)
///
/// # Errors
/// None expected (a lattice or step the codec refuses).
pub fn detail_priors() -> Result<Vec<u8>> {
    use crate::codec::detail::{Transform, WalkModels};
    let mut models = WalkModels::fresh();
    for (relief, seed, delta) in PRIOR_TERRAINS {
        let n = PRIOR_SIZE;
        let grid = crate::synthetic::fractal_terrain(n, n, relief, seed);
        let (_, residual) = lattice_residual(&grid, PRIOR_SPACING, 1e-3)?;
        Transform::new(&residual, n, n).learn(delta, &mut models)?;
        models = WalkModels::primed_from(&models.table(PRIOR_CAP));
    }
    Ok(models.table(PRIOR_CAP))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_included_starting_states_are_the_ones_learned() {
        let table = super::detail_priors().unwrap();
        let included: &[u8] = include_bytes!("codec/detail_priors.bin");
        assert_eq!(table.len(), included.len(), "one entry per model");
        assert!(
            table == included,
            "the included table is not what `examples/train_priors.rs` learns"
        );
    }
}
