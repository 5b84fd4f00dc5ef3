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
    /// Each tile's cells of an overview level, once read (a sixty-fourth of the tile
    /// at level 3: kept for the reader's life).
    overviews: Mutex<OverviewTiles>,
    solved: AtomicUsize,
}

/// Each (level, tile)'s cells of an overview level.
type OverviewTiles = HashMap<(usize, usize), Arc<Vec<f64>>>;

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
            overviews: Mutex::new(HashMap::new()),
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
    /// solved (then cached): with `split`, its layers decoded at once (see
    /// `lattice::tile_values`).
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

    /// Overview levels: level `k` (1 to this) is the grid reduced `2^k` times on each
    /// side ([`Self::overview_size`]), down to the first level at most 256 cells on its
    /// longer side (0 for grids of at most 256 cells a side).
    pub fn overview_count(&self) -> usize {
        let h = &self.parts.header;
        let mut side = h.rows.max(h.cols);
        let mut levels = 0;
        while side > 256 && levels < 30 {
            side = side.div_ceil(2);
            levels += 1;
        }
        levels
    }

    /// Rows and columns of overview level `level` (0 the grid itself): the grid's,
    /// divided by `2^level` and rounded up.
    pub fn overview_size(&self, level: usize) -> (usize, usize) {
        let h = &self.parts.header;
        let f = 1usize << level.min(30);
        (h.rows.div_ceil(f), h.cols.div_ceil(f))
    }

    /// The cells of `window` of overview level `level` (1 to [`Self::overview_count`];
    /// 0 reads the grid as [`Self::read`] does): each cell stands for the `2^level`-cell
    /// square of the grid it covers, void where the square's centre cell is. A tile with
    /// a detail layer, or a lattice at least as fine as the level, gives its lattice's
    /// surface low-passed to the level's frequencies at the square's centre, plus the
    /// detail layer low-passed over the square (the layer's finest levels neither
    /// decoded nor inverted), without the correction layer or the curvature limit: a
    /// fraction of a tile's decode, nearer the square's mean than its centre cell is on
    /// smooth terrain. Any other tile (a coarse lattice whose correction layer carries
    /// the terrain) is solved, and gives the decoded cell at the square's centre. Each
    /// tile's cells of a level are kept once read. Values are as the original's sample
    /// type holds them.
    ///
    /// ```
    /// use odetlap::{compress, decompress, Config, DecodeLimits, Grid, Reader, Rect, Target};
    ///
    /// let grid = Grid::from_fn(1200, 300, |r, c| (400.0 * (r as f64 / 300.0).sin() + c as f64).round());
    /// let file = compress(&grid, &Config::new(Target::MaxError(0.5))?)?;
    /// let reader = Reader::new(&file, &DecodeLimits::default())?;
    /// assert_eq!((reader.overview_count(), reader.overview_size(3)), (3, (150, 38)));
    /// let small = reader.read_overview(3, Rect::whole(150, 38))?;
    /// assert!((small.get(10, 10) - grid.get(84, 84)).abs() < 3.0); // about its 8x8 cells' middle
    /// # Ok::<(), odetlap::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::InvalidInput`](crate::Error::InvalidInput) for a level past
    /// [`Self::overview_count`] or a window that is empty or leaves the level;
    /// [`Error::Corrupt`](crate::Error::Corrupt) as [`Self::read`].
    pub fn read_overview(&self, level: usize, window: Rect) -> Result<Grid> {
        if level == 0 {
            return self.read(window);
        }
        if level > self.overview_count() {
            return Err(crate::Error::InvalidInput(format!(
                "overview level {level} of {}",
                self.overview_count()
            )));
        }
        let (rows, cols) = self.overview_size(level);
        let fake = Header {
            rows,
            cols,
            ..self.parts.header.clone()
        };
        let win = checked_window(Some(window), &fake)?;
        let ranges = self.overview_ranges(level);
        let wanted: Vec<usize> = (0..ranges.len())
            .filter(|&t| {
                let (ri, rj) = &ranges[t];
                ri.start < win.r1 && win.r0 < ri.end && rj.start < win.c1 && win.c0 < rj.end
            })
            .collect();
        // Tiles read whole take every thread the cheap ones leave when they are fewer
        // than the threads (the values do not depend on it).
        let whole = wanted
            .iter()
            .filter(|&&t| crate::lattice::overview_reads_whole(&self.parts.lattice.tiles[t], level))
            .count();
        let split = whole < rayon::current_num_threads();
        let parts: Vec<Arc<Vec<f64>>> = wanted
            .par_iter()
            .map(|&t| self.overview_tile(level, t, &ranges[t], split))
            .collect::<Result<_>>()?;
        let mut out = vec![0.0; win.rows() * win.cols()];
        for (&t, values) in wanted.iter().zip(&parts) {
            let (ri, rj) = &ranges[t];
            let rect = Rect {
                r0: ri.start,
                r1: ri.end,
                c0: rj.start,
                c1: rj.end,
            };
            copy_cells(values, rect, &mut out, win);
        }
        Grid::new(win.rows(), win.cols(), out)
    }

    /// For each tile, the rows and columns of overview level `level` whose cells have
    /// their centre (the grid's cell [`Self::read_overview`] takes) in the tile.
    fn overview_ranges(
        &self,
        level: usize,
    ) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)> {
        let f = 1usize << level;
        let h = &self.parts.header;
        let (rows, cols) = self.overview_size(level);
        let centre = |i: usize, n: usize| overview_centre(i, f, n);
        // The overview indices whose centres lie in `a..b` of an axis of `n` cells.
        let span = |a: usize, b: usize, len: usize, n: usize| {
            let lo = (0..len).position(|i| centre(i, n) >= a).unwrap_or(len);
            let hi = (lo..len).find(|&i| centre(i, n) >= b).unwrap_or(len);
            lo..hi
        };
        self.parts
            .lattice
            .tiles
            .iter()
            .map(|t| {
                (
                    span(t.rect.r0, t.rect.r1, rows, h.rows),
                    span(t.rect.c0, t.rect.c1, cols, h.cols),
                )
            })
            .collect()
    }

    /// Tile `t`'s cells of overview level `level` (`range`, row-major), from the cache
    /// of overview tiles or computed (then cached); `split` as [`Self::tile_values`]'s.
    fn overview_tile(
        &self,
        level: usize,
        t: usize,
        (ri, rj): &(std::ops::Range<usize>, std::ops::Range<usize>),
        split: bool,
    ) -> Result<Arc<Vec<f64>>> {
        let key = (level, t);
        if let Some(v) = self
            .overviews
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .get(&key)
        {
            return Ok(Arc::clone(v));
        }
        let values = Arc::new(self.overview_cells(t, level, (ri, rj), split)?);
        self.overviews
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .insert(key, Arc::clone(&values));
        Ok(values)
    }

    /// Tile `t`'s cells of overview level `level` (rows `ri`, columns `rj` of the level,
    /// row-major): from its lattice and detail layer
    /// ([`tile_overview`](crate::lattice::tile_overview)) at each square's centre, void
    /// where the square's centre cell is; a tile of voids from the solved tile.
    fn overview_cells(
        &self,
        t: usize,
        level: usize,
        (ri, rj): (&std::ops::Range<usize>, &std::ops::Range<usize>),
        split: bool,
    ) -> Result<Vec<f64>> {
        let f = 1usize << level;
        let parts = &self.parts;
        let h = &parts.header;
        let tile = &parts.lattice.tiles[t];
        let rect = tile.rect;
        let st = h.sample_type;
        // The centre of overview cell i's square, in the tile (the last square of an
        // axis may be cut short by the grid's edge).
        let middle = |i: usize, n: usize, start: usize| {
            let first = i * f;
            first as f64 + (f.min(n - first) - 1) as f64 / 2.0 - start as f64
        };
        let xs: Vec<f64> = ri.clone().map(|i| middle(i, h.rows, rect.r0)).collect();
        let ys: Vec<f64> = rj.clone().map(|j| middle(j, h.cols, rect.c0)).collect();
        let centres = |range: &std::ops::Range<usize>, n: usize| -> Vec<usize> {
            range.clone().map(|i| overview_centre(i, f, n)).collect()
        };
        let (rows, cols) = (centres(ri, h.rows), centres(rj, h.cols));
        let void = |r: usize, c: usize| parts.mask.as_ref().is_some_and(|m| m[r * h.cols + c]);
        let mut out = Vec::with_capacity(rows.len() * cols.len());
        match crate::lattice::tile_overview(tile, h.r, level, &xs, &ys)? {
            Some(z) => {
                for (&r, line) in rows.iter().zip(z.chunks_exact(cols.len().max(1))) {
                    for (&c, &v) in cols.iter().zip(line) {
                        out.push(if void(r, c) {
                            f64::NAN
                        } else {
                            st.represent(v)
                        });
                    }
                }
            }
            None => {
                let z = self.tile_values(t, split)?;
                for &r in &rows {
                    for &c in &cols {
                        out.push(z[(r - rect.r0) * rect.cols() + (c - rect.c0)]);
                    }
                }
            }
        }
        Ok(out)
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

/// The grid's cell, of an axis of `n` cells, at the centre of overview index `i` at
/// factor `f` (the last cell for a square that passes the edge).
fn overview_centre(i: usize, f: usize, n: usize) -> usize {
    (i * f + f / 2).min(n - 1)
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
