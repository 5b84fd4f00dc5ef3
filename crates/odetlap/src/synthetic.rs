//! Synthetic terrains made in code, for the demo and for tests that must run without
//! data files. Deterministic for a given seed.

use crate::grid::Grid;

/// A rugged terrain: a sum of octaves of smoothly interpolated value noise (fBm) plus a
/// regional tilt, scaled to roughly `relief` metres above 200 m and rounded to whole
/// metres like an integer DEM.
///
/// ```
/// let dem = odetlap::synthetic::fractal_terrain(128, 128, 800.0, 7);
/// let (lo, hi) = dem.range().unwrap();
/// assert!(hi - lo > 100.0 && dem.values().iter().all(|v| v.fract() == 0.0));
/// assert_eq!(dem, odetlap::synthetic::fractal_terrain(128, 128, 800.0, 7)); // seeded
/// ```
pub fn fractal_terrain(rows: usize, cols: usize, relief: f64, seed: u64) -> Grid {
    let hash = |x: i64, y: i64, o: u64| -> f64 {
        let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ seed.wrapping_mul(0x1656_67B1_9E37_79F9)
            ^ o.wrapping_mul(0xD6E8_FEB8_6659_FD93);
        h ^= h >> 33;
        h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        h ^= h >> 33;
        (h >> 11) as f64 / (1u64 << 53) as f64
    };
    let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
    let noise = |x: f64, y: f64, o: u64| -> f64 {
        let (xi, yi) = (x.floor() as i64, y.floor() as i64);
        let (tx, ty) = (smooth(x - xi as f64), smooth(y - yi as f64));
        let a = hash(xi, yi, o) * (1.0 - tx) + hash(xi + 1, yi, o) * tx;
        let b = hash(xi, yi + 1, o) * (1.0 - tx) + hash(xi + 1, yi + 1, o) * tx;
        a * (1.0 - ty) + b * ty
    };
    let base = 64.0;
    Grid::from_fn(rows, cols, |r, c| {
        let (x, y) = (c as f64 / base, r as f64 / base);
        let mut v = 0.0;
        let mut amp = 1.0;
        let mut freq = 1.0;
        for o in 0..6 {
            v += amp * noise(x * freq, y * freq, o);
            amp *= 0.5;
            freq *= 2.0;
        }
        let tilt = 0.3 * (c as f64 / cols.max(1) as f64) - 0.2 * (r as f64 / rows.max(1) as f64);
        (200.0 + relief * (v / 1.97 + tilt)).round()
    })
}

/// A rough terrain its neighbours predict: each cell the mean of its west and north
/// neighbours' (500 m past the edges) plus uniform noise of up to `noise` / 2 metres either
/// way (a linear congruential sequence from `seed`), rounded to whole metres.
///
/// ```
/// use odetlap::synthetic::rough_terrain;
///
/// let g = rough_terrain(30, 40, 8.0, 1);
/// assert_eq!(g, rough_terrain(30, 40, 8.0, 1)); // the same grid from the same seed
/// assert!(g.values().iter().all(|v| v.fract() == 0.0 && (v - 500.0).abs() < 400.0));
/// ```
pub fn rough_terrain(rows: usize, cols: usize, noise: f64, seed: u64) -> Grid {
    let mut x = seed;
    let mut v = vec![500.0f64; rows * cols];
    for i in 0..rows * cols {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let u = (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        let (r, c) = (i / cols, i % cols);
        let w = if c > 0 { v[i - 1] } else { 500.0 };
        let n = if r > 0 { v[i - cols] } else { 500.0 };
        v[i] = ((w + n) / 2.0 + noise * u).round();
    }
    Grid::new(rows, cols, v).expect("rows x cols values")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_rugged_and_integral() {
        let a = fractal_terrain(64, 80, 800.0, 3);
        assert_eq!(a, fractal_terrain(64, 80, 800.0, 3));
        assert_ne!(a, fractal_terrain(64, 80, 800.0, 4));
        let (lo, hi) = a.range().unwrap();
        assert!(hi - lo > 200.0, "relief {lo}..{hi}");
        assert!(a.values().iter().all(|v| v.fract() == 0.0));
    }

    #[test]
    fn rough_terrain_is_deterministic_and_integral() {
        let a = rough_terrain(20, 30, 80.0, 99);
        assert_eq!(a, rough_terrain(20, 30, 80.0, 99));
        assert_ne!(a, rough_terrain(20, 30, 80.0, 98));
        assert!(a.values().iter().all(|v| v.fract() == 0.0));
        // Each cell within the noise of its neighbours' mean.
        let v = a.values();
        for i in 31..v.len() {
            if i % 30 > 0 {
                assert!((v[i] - (v[i - 1] + v[i - 30]) / 2.0).abs() <= 40.5);
            }
        }
    }
}
