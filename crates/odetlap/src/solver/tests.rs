//! The solver against a dense least-squares solve of the original over-determined system.

use super::*;
use crate::error::Error;
use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// Dense QR least squares of `[R·L; P] z = [0; h]`.
fn dense_reference(rows: usize, cols: usize, r: f64, points: &[(usize, f64)]) -> Vec<f64> {
    let n = rows * cols;
    let m = n + points.len();
    let mut a = Mat::<f64>::zeros(m, n);
    let mut b = Mat::<f64>::zeros(m, 1);
    for row in 0..rows {
        for col in 0..cols {
            let k = row * cols + col;
            let nb: Vec<usize> = neighbours(rows, cols, row, col).collect();
            a[(k, k)] = r * nb.len() as f64;
            for j in nb {
                a[(k, j)] = -r;
            }
        }
    }
    for (p, &(i, h)) in points.iter().enumerate() {
        a[(n + p, i)] = 1.0;
        b[(n + p, 0)] = h;
    }
    let z = a.qr().solve_lstsq(&b);
    (0..n).map(|i| z[(i, 0)]).collect()
}

fn random_points(rng: &mut Xoshiro256PlusPlus, n: usize, count: usize) -> Vec<(usize, f64)> {
    let idx = rand::seq::index::sample(rng, n, count);
    idx.iter()
        .map(|i| (i, rng.random_range(-500.0..2500.0)))
        .collect()
}

#[test]
fn matches_dense_least_squares() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let shapes = [
        (1, 2),
        (2, 2),
        (3, 5),
        (5, 3),
        (7, 7),
        (4, 12),
        (12, 9),
        (12, 12),
    ];
    for &(rows, cols) in &shapes {
        for &r in &[0.01, 1.0, 10.0] {
            let n = rows * cols;
            for &count in &[1, (n / 5).max(1), n / 2 + 1, n] {
                let points = random_points(&mut rng, n, count);
                let mut solver = Solver::new(rows, cols, r).unwrap();
                let z = solver.solve(&points).unwrap();
                let reference = dense_reference(rows, cols, r, &points);
                let diff: f64 = z.iter().zip(&reference).map(|(a, b)| (a - b).powi(2)).sum();
                let norm: f64 = reference.iter().map(|v| v * v).sum();
                let rel = (diff / norm).sqrt();
                assert!(
                    rel < 1e-6,
                    "{rows}x{cols} r={r} points={count}: relative error {rel:e}"
                );
            }
        }
    }
}

#[test]
fn reuses_the_analysis_across_point_sets() {
    let (rows, cols) = (9, 11);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut solver = Solver::new(rows, cols, 0.01).unwrap();
    for count in [3, 20, 60] {
        let points = random_points(&mut rng, rows * cols, count);
        let z = solver.solve(&points).unwrap();
        let fresh = Solver::new(rows, cols, 0.01)
            .unwrap()
            .solve(&points)
            .unwrap();
        assert_eq!(z, fresh, "a reused analysis must give the same bits");
    }
}

#[test]
fn a_constant_is_reproduced_exactly_enough() {
    // L·1 = 0, so a constant field through constant points has zero residual.
    let mut solver = Solver::new(6, 8, 0.01).unwrap();
    let z = solver.solve(&[(0, 42.0), (47, 42.0), (20, 42.0)]).unwrap();
    assert!(z.iter().all(|v| (v - 42.0).abs() < 1e-9), "{z:?}");
}

#[test]
fn small_r_interpolates_the_points() {
    let mut solver = Solver::new(10, 10, 1e-3).unwrap();
    let points = [(11, 100.0), (55, 300.0), (88, 150.0)];
    let z = solver.solve(&points).unwrap();
    for &(i, h) in &points {
        assert!((z[i] - h).abs() < 0.01, "cell {i}: {} vs {h}", z[i]);
    }
}

#[test]
fn rejects_bad_points_and_parameters() {
    assert!(matches!(
        Solver::new(4, 4, 0.0),
        Err(Error::InvalidConfig(_))
    ));
    assert!(matches!(
        Solver::new(4, 4, f64::NAN),
        Err(Error::InvalidConfig(_))
    ));
    assert!(matches!(
        Solver::new(1, 1, 1.0),
        Err(Error::InvalidConfig(_))
    ));
    let mut s = Solver::new(3, 3, 0.01).unwrap();
    assert!(s.solve(&[]).is_err());
    assert!(s.solve(&[(9, 1.0)]).is_err());
    assert!(s.solve(&[(2, 1.0), (2, 3.0)]).is_err());
    assert!(s.solve(&[(2, f64::NAN)]).is_err());
}
