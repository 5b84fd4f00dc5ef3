//! Visibility index (Ray and Franklin; paper 4.1.3): approximate how much of its
//! neighbourhood each cell sees, then prefer cells that see little.
//!
//! For each valid cell p, `targets` cells are drawn uniformly in the disc of radius
//! `radius` around it (paper: r = 25, k = 10; draws off the grid or on voids are drawn
//! again, up to a bound); a target is visible when no cell on the segment between them
//! rises above the sight line, observer and target both on the terrain. VIX(p) is the
//! fraction visible.
//!
//! The paper says small VIX values should be likelier, "weighted by the VIX values
//! distribution" so that frequent values get a higher factor, but gives no formula. Our
//! choice (also in `docs/algorithm.md`): a cell with `v` of its `k` targets visible has
//! weight `(k + 1 − v) · f(v)`, with `f(v)` the fraction of cells with that count; cells are
//! drawn without replacement with probability proportional to weight (seeded).

use crate::grid::Grid;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// Paper defaults.
pub(crate) const RADIUS: f64 = 25.0;
pub(crate) const TARGETS: usize = 10;

/// Terrain height at fractional `(r, c)` by bilinear interpolation of the valid cells
/// around it (`None` when all four are void).
fn height(grid: &Grid, r: f64, c: f64) -> Option<f64> {
    let cols = grid.cols();
    let (r0, c0) = (r.floor() as usize, c.floor() as usize);
    let (r1, c1) = ((r0 + 1).min(grid.rows() - 1), (c0 + 1).min(cols - 1));
    let (fr, fc) = (r - r0 as f64, c - c0 as f64);
    let (mut sum, mut wsum) = (0.0, 0.0);
    for (rr, cc, w) in [
        (r0, c0, (1.0 - fr) * (1.0 - fc)),
        (r0, c1, (1.0 - fr) * fc),
        (r1, c0, fr * (1.0 - fc)),
        (r1, c1, fr * fc),
    ] {
        let z = grid.values()[rr * cols + cc];
        if !z.is_nan() && w > 0.0 {
            sum += w * z;
            wsum += w;
        }
    }
    (wsum > 0.0).then(|| sum / wsum)
}

/// True when cell `(tr, tc)` is visible from `(or, oc)`: the terrain, interpolated
/// bilinearly at one sample per unit step along the segment, stays at or below the sight
/// line between the two cells' elevations (observer and target on the ground).
fn visible(grid: &Grid, or: usize, oc: usize, tr: usize, tc: usize) -> bool {
    let cols = grid.cols();
    let zo = grid.values()[or * cols + oc];
    let zt = grid.values()[tr * cols + tc];
    let (dr, dc) = (tr as f64 - or as f64, tc as f64 - oc as f64);
    let steps = dr.abs().max(dc.abs()).ceil() as usize;
    let tolerance = 1e-9 * (zo.abs() + zt.abs() + 1.0);
    for s in 1..steps {
        let t = s as f64 / steps as f64;
        if let Some(z) = height(grid, or as f64 + t * dr, oc as f64 + t * dc) {
            if z > zo + t * (zt - zo) + tolerance {
                return false;
            }
        }
    }
    true
}

/// The number of visible targets (0 to `targets`) of every cell; `None` for voids.
pub(crate) fn visibility_counts(
    grid: &Grid,
    radius: f64,
    targets: usize,
    seed: u64,
) -> Vec<Option<usize>> {
    let (rows, cols) = (grid.rows(), grid.cols());
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..grid.len())
        .map(|p| {
            if !grid.is_valid(p) {
                return None;
            }
            let (pr, pc) = (p / cols, p % cols);
            let mut seen = 0;
            let mut drawn = 0;
            let mut tries = 0;
            while drawn < targets && tries < 20 * targets {
                tries += 1;
                // Uniform in the disc: radius ~ R·sqrt(u).
                let rad = radius * rng.random::<f64>().sqrt();
                let ang = std::f64::consts::TAU * rng.random::<f64>();
                let (tr, tc) = (
                    (pr as f64 + rad * ang.sin()).round(),
                    (pc as f64 + rad * ang.cos()).round(),
                );
                if tr < 0.0 || tc < 0.0 || tr >= rows as f64 || tc >= cols as f64 {
                    continue;
                }
                let (tr, tc) = (tr as usize, tc as usize);
                if (tr, tc) == (pr, pc) || !grid.is_valid(tr * cols + tc) {
                    continue;
                }
                drawn += 1;
                seen += visible(grid, pr, pc, tr, tc) as usize;
            }
            // Scale to `targets` when fewer could be drawn (tiny grids, many voids).
            Some(
                (seen * targets + drawn / 2)
                    .checked_div(drawn)
                    .unwrap_or(targets),
            )
        })
        .collect()
}

/// `count` distinct valid cells favouring low visibility. Ascending order.
///
/// The caller guarantees `count <= grid.valid_count()`.
pub(crate) fn vix_cells(grid: &Grid, count: usize, seed: u64) -> Vec<usize> {
    let counts = visibility_counts(grid, RADIUS, TARGETS, seed);
    let mut freq = [0usize; TARGETS + 1];
    for v in counts.iter().flatten() {
        freq[*v] += 1;
    }
    let valid = grid.valid_count() as f64;
    let weight = |i: usize| -> f64 {
        match counts[i] {
            Some(v) => (TARGETS + 1 - v) as f64 * freq[v] as f64 / valid,
            None => 0.0,
        }
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x5649_5800);
    let mut cells: Vec<usize> =
        rand::seq::index::sample_weighted(&mut rng, grid.len(), weight, count)
            .expect("weights are finite and not negative")
            .into_iter()
            .collect();
    cells.sort_unstable();
    cells
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_apex_of_a_cone_sees_most() {
        let n = 41;
        let g = Grid::from_fn(n, n, |r, c| {
            let d = ((r as f64 - 20.0).powi(2) + (c as f64 - 20.0).powi(2)).sqrt();
            500.0 - 10.0 * d
        });
        let counts = visibility_counts(&g, RADIUS, 40, 3);
        let apex = counts[20 * n + 20].unwrap();
        assert_eq!(apex, 40, "the apex sees every target");
        let max_elsewhere = (0..g.len())
            .filter(|&i| i != 20 * n + 20)
            .map(|i| counts[i].unwrap())
            .max()
            .unwrap();
        assert!(apex >= max_elsewhere);
        // A cell on the flank cannot see behind the apex.
        assert!(counts[20 * n + 2].unwrap() < 40);
    }

    #[test]
    fn a_pit_is_blind_and_a_plane_sees_all() {
        assert!(visible(
            &Grid::from_fn(5, 5, |r, c| (r + c) as f64),
            0,
            0,
            4,
            4
        ));
        let wall = Grid::from_fn(1, 5, |_, c| if c == 2 { 100.0 } else { 0.0 });
        assert!(!visible(&wall, 0, 0, 0, 4));
    }

    #[test]
    fn selection_is_distinct_valid_and_reproducible() {
        let mut g = Grid::from_fn(30, 30, |r, c| {
            ((r as f64 / 3.0).sin() + (c as f64 / 4.0).cos()) * 50.0
        });
        g.values_mut()[44] = f64::NAN;
        let a = vix_cells(&g, 200, 5);
        assert_eq!(a.len(), 200);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert!(a.iter().all(|&k| g.is_valid(k)));
        assert_eq!(a, vix_cells(&g, 200, 5));
    }
}
