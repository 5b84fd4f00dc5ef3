//! `Reader`: a format-1 file opened once (its header, georeferencing, void mask and tile
//! directory read), whose windows decode from the tiles that reach them, with a cache
//! of decoded tiles: what a GIS driver, a chunked array or a tile server reads through.

use crate::codec::{self, DecodeLimits, Header, Metadata};
use crate::decompress::{checked_window, limited_tile_values};
use crate::error::Result;
use crate::grid::Grid;
use crate::layout::Rect;
use crate::meta::RasterMeta;
use crate::solver::Transforms;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// An `.odtl` file opened for reading windows.
///
/// Opening checks the file (magic, version, features, length, checksum, limits) and
/// reads everything but the tiles' layers; [`Reader::read`] then solves only the tiles
/// that reach the window asked for and keeps them in a cache (by default up to
/// [`Reader::DEFAULT_CACHE_BYTES`]), so neighbouring windows do not solve a tile again.
/// A window's values are those of the same cells of [`decompress`](crate::decompress):
/// voids NaN, every value as the original's sample type holds it. Reads may run from
/// several threads at once.
///
/// ```
/// use odetlap::{compress, decompress, Config, DecodeLimits, Grid, Reader, Rect, Target};
///
/// let grid = Grid::from_fn(1500, 40, |r, c| ((r / 4 + c) % 60) as f64); // 2 tiles
/// let file = compress(&grid, &Config::new(Target::MaxError(1.0))?)?;
/// let reader = Reader::new(&file, &DecodeLimits::default())?;
/// assert_eq!(reader.tile_count(), 2);
/// let part = reader.read(Rect { r0: 10, r1: 20, c0: 5, c1: 9 })?;
/// assert_eq!(reader.tiles_solved(), 1); // the first tile alone
/// let all = decompress(&file)?;
/// assert_eq!(part.get(3, 2).to_bits(), all.get(13, 7).to_bits());
/// reader.read(Rect { r0: 0, r1: 30, c0: 0, c1: 40 })?; // from the cache
/// assert_eq!(reader.tiles_solved(), 1);
/// # Ok::<(), odetlap::Error>(())
/// ```
pub struct Reader {
    parts: codec::Parts,
    meta: RasterMeta,
    cache: Mutex<Cache>,
    solved: AtomicUsize,
}

/// Decoded tiles, the least recently used dropped first once they pass `capacity`
/// bytes.
struct Cache {
    capacity: usize,
    used: usize,
    clock: u64,
    tiles: HashMap<usize, (u64, Arc<Vec<f64>>)>,
}

impl Cache {
    fn get(&mut self, t: usize) -> Option<Arc<Vec<f64>>> {
        self.clock += 1;
        let clock = self.clock;
        self.tiles.get_mut(&t).map(|e| {
            e.0 = clock;
            Arc::clone(&e.1)
        })
    }

    fn put(&mut self, t: usize, values: Arc<Vec<f64>>) {
        let bytes = values.len() * 8;
        if bytes > self.capacity || self.tiles.contains_key(&t) {
            return;
        }
        while self.used + bytes > self.capacity {
            let Some((&oldest, _)) = self.tiles.iter().min_by_key(|(_, e)| e.0) else {
                break;
            };
            if let Some((_, v)) = self.tiles.remove(&oldest) {
                self.used -= v.len() * 8;
            }
        }
        self.clock += 1;
        self.used += bytes;
        self.tiles.insert(t, (self.clock, values));
    }
}

impl Reader {
    /// The cache's default size: 256 MiB of decoded tiles (32 tiles of 1,024 x 1,024
    /// cells).
    pub const DEFAULT_CACHE_BYTES: usize = 256 << 20;

    /// Opens `bytes` under `limits`.
    ///
    /// # Errors
    /// What [`decompress_with`](crate::decompress_with) gives for a file it cannot read
    /// or one past `limits`.
    pub fn new(bytes: &[u8], limits: &DecodeLimits) -> Result<Reader> {
        let parts = codec::read(bytes, limits)?;
        let meta = RasterMeta {
            sample_type: parts.header.sample_type,
            nodata: parts.header.nodata,
            georef: parts.georef.clone(),
        };
        Ok(Reader {
            parts,
            meta,
            cache: Mutex::new(Cache {
                capacity: Self::DEFAULT_CACHE_BYTES,
                used: 0,
                clock: 0,
                tiles: HashMap::new(),
            }),
            solved: AtomicUsize::new(0),
        })
    }

    /// This reader with a cache of at most `bytes` of decoded tiles (0: none; a window
    /// then solves every tile it reaches).
    #[must_use]
    pub fn with_cache_bytes(self, bytes: usize) -> Reader {
        let mut cache = self
            .cache
            .into_inner()
            .unwrap_or_else(PoisonError::into_inner);
        cache.capacity = bytes;
        cache.tiles.clear();
        cache.used = 0;
        Reader {
            cache: Mutex::new(cache),
            ..self
        }
    }

    /// The file's header (with the lattice nodes over all tiles in `points`).
    pub fn header(&self) -> &Header {
        &self.parts.header
    }

    /// The original raster's sample type, nodata and georeferencing.
    pub fn meta(&self) -> &RasterMeta {
        &self.meta
    }

    /// The file's metadata: encoder, bound asked, errors measured, tags.
    pub fn metadata(&self) -> &Metadata {
        &self.parts.metadata
    }

    /// Tiles down and across (1 x 1 for a file of one tile).
    pub fn tile_grid(&self) -> (usize, usize) {
        self.parts
            .lattice
            .layout
            .as_ref()
            .map_or((1, 1), |l| l.tile_grid())
    }

    /// Number of tiles.
    pub fn tile_count(&self) -> usize {
        self.parts.lattice.tiles.len()
    }

    /// The cells of tile `t` (row-major tile order).
    ///
    /// # Panics
    /// When `t` is not below [`Self::tile_count`].
    pub fn tile(&self, t: usize) -> Rect {
        self.parts.lattice.tiles[t].rect
    }

    /// The largest tile's rows and columns: a block size whose blocks each meet at most
    /// four tiles (tiles are cut evenly, so they differ by a cell at most).
    pub fn block_size(&self) -> (usize, usize) {
        let tiles = &self.parts.lattice.tiles;
        let rows = tiles.iter().map(|t| t.rect.rows()).max().unwrap_or(0);
        let cols = tiles.iter().map(|t| t.rect.cols()).max().unwrap_or(0);
        (rows, cols)
    }

    /// The tiles (row-major indices) that reach `window`.
    pub fn tiles_meeting(&self, window: Rect) -> Vec<usize> {
        let tiles = &self.parts.lattice.tiles;
        (0..tiles.len())
            .filter(|&t| tiles[t].rect.meets(&window))
            .collect()
    }

    /// How many tiles this reader has solved so far (a tile solved again after the
    /// cache dropped it counts again).
    pub fn tiles_solved(&self) -> usize {
        self.solved.load(Ordering::Relaxed)
    }

    /// The cells of `window`, row-major: voids NaN, every value as the original's
    /// sample type holds it (the values [`decompress`](crate::decompress) gives there).
    /// The tiles it reaches that are not in the cache are solved in parallel on the
    /// current rayon pool; the result does not depend on the number of threads.
    ///
    /// # Errors
    /// [`Error::InvalidInput`](crate::Error::InvalidInput) when the window is empty or
    /// leaves the grid; [`Error::Corrupt`](crate::Error::Corrupt) for a tile whose
    /// layers are damaged (the file's checksum held, so a damaged file written so).
    pub fn read(&self, window: Rect) -> Result<Grid> {
        let win = checked_window(Some(window), &self.parts.header)?;
        let mut out = vec![0.0; win.rows() * win.cols()];
        self.read_tiles_into(&self.tiles_meeting(win), win, &mut out)?;
        Grid::new(win.rows(), win.cols(), out)
    }

    /// The cells of tiles `tiles` (solved or from the cache) copied into `out`, the
    /// cells of `win`: tiles not cached solved in parallel, a tile a thread (or one tile
    /// with every thread).
    fn read_tiles_into(&self, tiles: &[usize], win: Rect, out: &mut [f64]) -> Result<()> {
        let split = tiles.len() < rayon::current_num_threads();
        let solved: Vec<Arc<Vec<f64>>> = tiles
            .par_iter()
            .map(|&t| self.tile_values(t, split))
            .collect::<Result<_>>()?;
        for (&t, values) in tiles.iter().zip(&solved) {
            copy_cells(values, self.tile(t), out, win);
        }
        Ok(())
    }

    /// Tile `t`'s values (voids NaN, as the raster's type holds them), from the cache or
    /// solved (then cached).
    fn tile_values(&self, t: usize, split: bool) -> Result<Arc<Vec<f64>>> {
        if let Some(v) = self.lock().get(t) {
            return Ok(v);
        }
        let parts = &self.parts;
        let tile = &parts.lattice.tiles[t];
        let cols = parts.header.cols;
        let void = parts.mask.as_ref().map(|m| tile.rect.cut(m, cols));
        let mut z = limited_tile_values(tile, parts, void.as_deref(), split, Transforms::Fastest)?;
        parts.header.sample_type.represent_all(&mut z);
        if let Some(m) = &void {
            for (v, &m) in z.iter_mut().zip(m) {
                if m {
                    *v = f64::NAN;
                }
            }
        }
        self.solved.fetch_add(1, Ordering::Relaxed);
        let z = Arc::new(z);
        self.lock().put(t, Arc::clone(&z));
        Ok(z)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Cache> {
        self.cache.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl std::fmt::Debug for Reader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reader")
            .field("header", &self.parts.header)
            .field("tiles", &self.tile_count())
            .field("tiles_solved", &self.tiles_solved())
            .finish_non_exhaustive()
    }
}

/// The cells of `tile` (its values `values`, row-major) that lie in `win` copied into
/// `out`, the cells of `win` row-major.
fn copy_cells(values: &[f64], tile: Rect, out: &mut [f64], win: Rect) {
    let (r0, r1) = (tile.r0.max(win.r0), tile.r1.min(win.r1));
    let (c0, c1) = (tile.c0.max(win.c0), tile.c1.min(win.c1));
    if r0 >= r1 || c0 >= c1 {
        return;
    }
    for r in r0..r1 {
        let from = (r - tile.r0) * tile.cols() + (c0 - tile.c0);
        let to = (r - win.r0) * win.cols() + (c0 - win.c0);
        out[to..to + (c1 - c0)].copy_from_slice(&values[from..from + (c1 - c0)]);
    }
}
