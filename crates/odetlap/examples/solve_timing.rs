//! Times the parts of one ODETLAP solve on a synthetic grid: `cargo run --release --example solve_timing -- 400`.
use odetlap::solver::Solver;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let t = Instant::now();
    let mut s = Solver::new(n, n, 0.01).unwrap();
    println!("analysis {:.3} s", t.elapsed().as_secs_f64());
    let points: Vec<(usize, f64)> = (0..1000)
        .map(|i| ((i * 7919) % (n * n), (i % 97) as f64))
        .collect();
    let mut pts = points.clone();
    pts.sort_unstable_by_key(|p| p.0);
    pts.dedup_by_key(|p| p.0);
    for _ in 0..3 {
        let t = Instant::now();
        let z = s.solve(&pts).unwrap();
        println!("solve {:.3} s ({})", t.elapsed().as_secs_f64(), z[0]);
    }
}
