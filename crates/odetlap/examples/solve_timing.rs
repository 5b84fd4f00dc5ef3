//! Times one ODETLAP solve on an n x n grid by each exact method:
//! `cargo run --release --example solve_timing -- 400 [POINTS, default 1000]`.
use odetlap::solver::Solver;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let m: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let points: Vec<(usize, f64)> = (0..m)
        .map(|i| ((i * 7919) % (n * n), (i % 97) as f64))
        .collect();
    let mut pts = points;
    pts.sort_unstable_by_key(|p| p.0);
    pts.dedup_by_key(|p| p.0);
    let mut s = Solver::new(n, n, 0.01).unwrap();
    for round in 0..3 {
        let t = Instant::now();
        let a = s.solve_point_space(&pts).unwrap();
        let point_space = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let b = s.solve_sparse(&pts).unwrap();
        let sparse = t.elapsed().as_secs_f64();
        let diff = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        println!(
            "round {round}: point space {point_space:.3} s, sparse {sparse:.3} s \
             (the first rounds include setup and analysis), largest difference {diff:e}"
        );
    }
}
