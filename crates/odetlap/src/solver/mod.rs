//! The ODETLAP reconstruction: least-squares solution of the over-determined system
//!
//! ```text
//!   R · (deg(c)·z_c − Σ_{n ∈ N(c)} z_n) = 0      for every cell c (N = existing 4-neighbours)
//!                                   z_p = h_p    for every stored point p
//! ```
//!
//! through its normal equations `(R²·LᵀL + PᵀP) z = Pᵀh`, which are sparse and SPD once at
//! least one point is stored. Two exact methods solve them (see [`Solver`](crate::solver::Solver)): for few
//! points, the point-space solve (`Spectral`) through the discrete cosine transform;
//! otherwise a sparse Cholesky factorization, whose sparsity pattern depends only on the
//! grid shape (PᵀP is diagonal and LᵀL has a full diagonal), so the symbolic analysis is
//! done once per shape (and shared between threads) and each solve redoes only the
//! numeric factorization.
//!
//! Everything runs sequentially (`Par::Seq`): the result is bit-for-bit the same on every
//! machine with the same build, whatever the thread count.

mod dct;
#[cfg(feature = "research")]
mod incremental;
mod lattice;
mod shape;
mod sparse;
mod spectral;
mod system;
#[cfg(feature = "research")]
mod window;

pub use dct::Transforms;
#[cfg(feature = "research")]
pub use incremental::IncrementalSolver;
// The lattice's solver alone, for the benches (`benches/lattice.rs`); the crate's own
// otherwise.
#[cfg(feature = "bench")]
#[doc(hidden)]
pub use lattice::{LatticeShape, LatticeSolver};
#[cfg(not(feature = "bench"))]
pub(crate) use lattice::{LatticeShape, LatticeSolver};
pub use sparse::Solver;
#[cfg(feature = "research")]
pub use window::WindowedSolver;

#[cfg(test)]
use system::neighbours;

#[cfg(test)]
mod tests;
