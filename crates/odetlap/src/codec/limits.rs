//! Limits a caller sets on what a file may make the decoder allocate.

use crate::error::{Error, Limit, Result};

/// Limits the decoder enforces before it allocates anything sized by the file, so that a
/// small file cannot make it allocate gigabytes (a 5 KB file can claim a 9000x12000
/// grid of voids). A file past a limit is refused with [`Error::LimitExceeded`], whose
/// message names the field to raise; the defaults take any grid up to 8192x8192.
///
/// ```
/// use odetlap::DecodeLimits;
///
/// // A 20000x20000 DEM: raise the cell limit, and the memory limit with it.
/// let limits = DecodeLimits::default().with_max_cells(400_000_000);
/// assert_eq!(limits.max_cells, 400_000_000);
/// assert!(limits.max_memory >= DecodeLimits::memory_for(20_000, 20_000, 1024 * 1024));
/// assert_eq!(DecodeLimits::default(), DecodeLimits::DEFAULT);
/// assert_eq!(DecodeLimits::memory_for(100, 100, 1024), 100 * 100 * 9 + 1024 * 128);
/// assert_eq!(DecodeLimits::NONE.max_cells, u64::MAX); // for a file this process just wrote
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeLimits {
    /// Largest grid, in cells, the decoder accepts. Default: 2^26 (67,108,864 cells,
    /// 512 MiB as float64: 8192x8192).
    pub max_cells: u64,
    /// Largest memory, in bytes, the decode may take by the decoder's own upper estimate
    /// ([`DecodeLimits::memory_for`]): checked once the tile directory is read, before the
    /// grid is allocated. Default: 2^31 (2 GiB).
    pub max_memory: u64,
    /// Largest grid, in cells, solved in one piece (an untiled file of the paper's
    /// method; tiled files solve tile by tile in bounded memory). One solve takes far
    /// more memory than its grid (the sparse factor holds about 90 values a cell at
    /// 160x160, more on larger grids), so a small file claiming a huge untiled grid is
    /// refused. Default: 2^22 (2048x2048); the encoder tiles grids over 512 cells a side
    /// unless told not to.
    pub max_solve_cells: u64,
}

impl DecodeLimits {
    /// No limits: for a file this process has just written from a grid it holds.
    pub const NONE: DecodeLimits = DecodeLimits {
        max_cells: u64::MAX,
        max_memory: u64::MAX,
        max_solve_cells: u64::MAX,
    };
    /// The defaults: 2^26 cells, 2 GiB, 2^22 cells solved in one piece.
    pub const DEFAULT: DecodeLimits = DecodeLimits {
        max_cells: 1 << 26,
        max_memory: 1 << 31,
        max_solve_cells: 1 << 22,
    };
    /// Bytes the decoder takes for a grid's own memory: the float64 grid it returns and
    /// the void mask (9 bytes a cell).
    const GRID_BYTES_PER_CELL: u64 = 9;
    /// Bytes a cell of one tile being decoded takes at most beyond the grid: the
    /// lattice's surface, the detail layer's coefficients and wavelet strips, the
    /// correction offsets (a 400x400 tile's decode measured 7.3 MB, 46 bytes a cell).
    const TILE_BYTES_PER_CELL: u64 = 64;

    /// These limits with `max_cells` cells, and `max_memory` raised (never lowered) to
    /// what a grid of that many cells takes ([`Self::memory_for`] with tiles of 2^20
    /// cells).
    pub fn with_max_cells(mut self, max_cells: u64) -> Self {
        self.max_cells = max_cells;
        let side = (max_cells as f64).sqrt().ceil() as u64;
        self.max_memory = self.max_memory.max(Self::memory_for(side, side, 1 << 20));
        self
    }

    /// The decoder's upper estimate of the memory a decode takes, in bytes: 9 bytes a
    /// cell of a `rows` x `cols` grid and 64 bytes a cell of its largest tile
    /// (`tile_cells`), for each of the two tiles a core decodes at once on a machine of
    /// one core (saturating: never wraps).
    pub fn memory_for(rows: u64, cols: u64, tile_cells: u64) -> u64 {
        rows.saturating_mul(cols)
            .saturating_mul(Self::GRID_BYTES_PER_CELL)
            .saturating_add(tile_cells.saturating_mul(2 * Self::TILE_BYTES_PER_CELL))
    }

    /// Refuses a `rows` x `cols` grid of more than `max_cells` cells.
    pub(crate) fn check_cells(&self, rows: usize, cols: usize) -> Result<u64> {
        let cells = (rows as u64).saturating_mul(cols as u64);
        if cells > self.max_cells {
            return Err(Error::limit(
                Limit::Cells,
                format!(
                    "the file claims a {rows}x{cols} grid of {cells} cells, over the decoder's \
                     limit of {} cells (raise DecodeLimits::max_cells to decode it)",
                    self.max_cells
                ),
            ));
        }
        Ok(cells)
    }

    /// Refuses a decode of a `rows` x `cols` grid whose largest tile has `tile_cells`
    /// cells when [`Self::memory_for`] is over `max_memory`.
    pub(crate) fn check_memory(&self, rows: usize, cols: usize, tile_cells: usize) -> Result<()> {
        let need = Self::memory_for(rows as u64, cols as u64, tile_cells as u64);
        if need > self.max_memory {
            return Err(Error::limit(
                Limit::Memory,
                format!(
                    "decoding the {rows}x{cols} grid takes up to {need} bytes, over the decoder's \
                     limit of {} bytes (raise DecodeLimits::max_memory to decode it)",
                    self.max_memory
                ),
            ));
        }
        Ok(())
    }
}

impl Default for DecodeLimits {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The cells of a `rows` x `cols` grid, refused when they do not fit in this machine's
/// address range (a header checked against no limits can claim any size).
pub(crate) fn grid_cells(rows: usize, cols: usize) -> Result<usize> {
    rows.checked_mul(cols).ok_or_else(|| {
        Error::limit(
            Limit::AddressSpace,
            format!("a {rows}x{cols} grid does not fit in this machine's memory"),
        )
    })
}
