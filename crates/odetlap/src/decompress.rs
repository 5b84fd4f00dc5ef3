//! `decompress`: a file's parts read and solved (in one piece, tile by tile, or as a
//! lattice), corrections added and voids restored; and the encoder's check of its own
//! output.

use crate::codec::directory::{LatticeParts, LatticeTile};
use crate::codec::{self, DecodeLimits, Header};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::lattice::tile_values;
use crate::layout::Rect;
use crate::meta::{RasterMeta, SampleType};
use crate::metrics::{ErrorStats, StatsAccumulator};
use crate::solver::Transforms;
use rayon::prelude::*;

/// A decompressed grid with the metadata of its original: what
/// [`decompress_with`](crate::decompress_with) returns (an example there).
#[non_exhaustive]
#[derive(Debug, Clone)]
pub struct Decompressed {
    /// The reconstruction as solved, in `f64`; void cells are NaN. For a file holding a
    /// curvature limit the values are already as the raster's type holds them, with no
    /// cell curved past the limit (`docs/format.md`, *`CURV`: the curvature limit*).
    pub grid: Grid,
    /// Sample type, nodata and georeferencing of the original.
    pub meta: RasterMeta,
    /// The file header.
    pub header: Header,
}

/// `grid` with every value as a raster of `sample_type` holds it (see
/// [`SampleType::represent`]).
///
/// ```
/// use odetlap::{represent, Grid, SampleType};
///
/// let g = Grid::new(1, 3, vec![2.5, 70000.0, f64::NAN])?;
/// assert_eq!(represent(&g, SampleType::U16).values()[..2], [3.0, 65535.0]);
/// # Ok::<(), odetlap::Error>(())
/// ```
pub fn represent(grid: &Grid, sample_type: SampleType) -> Grid {
    represented(grid.clone(), sample_type)
}

/// [`represent`] in place: `grid`'s own values (a decoder's grid, no copy).
pub(crate) fn represented(mut grid: Grid, sample_type: SampleType) -> Grid {
    sample_type.represent_all(grid.values_mut());
    grid
}

/// The error of `bytes` as decoded, checked to be the encoder's own figure `expected`
/// and, when `bound` is given, within it: a file that fails is not returned.
pub(crate) fn verified(
    bytes: &[u8],
    grid: &Grid,
    sample_type: SampleType,
    expected: &ErrorStats,
    bound: Option<f64>,
) -> Result<ErrorStats> {
    let parts = codec::read(bytes, &DecodeLimits::NONE)?;
    let (stats, gathered) = lattice_stats(&parts, grid, sample_type)?;
    checked(stats, gathered, expected, bound)
}

/// `stats` (gathered row-major) if the figures `gathered` as the encoder gathers them
/// are `expected` and the largest error is within `bound`.
pub(crate) fn checked(
    stats: ErrorStats,
    gathered: ErrorStats,
    expected: &ErrorStats,
    bound: Option<f64>,
) -> Result<ErrorStats> {
    if gathered != *expected {
        return Err(Error::Solver(format!(
            "the decoded file differs from the encoder's surface (max error {} against {}): not written",
            stats.max_abs, expected.max_abs
        )));
    }
    if let Some(e) = bound {
        if stats.max_abs > e {
            return Err(Error::Solver(format!(
                "the decoded file is {} from the original, over the bound {e}: not written",
                stats.max_abs
            )));
        }
    }
    Ok(stats)
}

/// The error figures of a format-1 file against `grid`: gathered row-major (the same
/// figures as [`compare`](crate::compare) on the decoded grid) and gathered tile by tile (row-major
/// within each) and merged in tile order, as the encoder gathers them. A band of tiles
/// is solved at a time.
fn lattice_stats(
    parts: &codec::Parts,
    grid: &Grid,
    sample_type: SampleType,
) -> Result<(ErrorStats, ErrorStats)> {
    let cols = parts.header.cols;
    let (mut rows, mut tiles) = (StatsAccumulator::default(), StatsAccumulator::default());
    // One band at a time (the encoder's check runs at its peak of memory: bands taken
    // together, as `lattice_window` takes them, would raise GEBCO's from 166 to 173 MB).
    for band in tile_bands(&parts.lattice) {
        let split = band.len() < rayon::current_num_threads();
        let written: Vec<Vec<f64>> = band
            .par_iter()
            .map(|t| {
                let void = parts.mask.as_ref().map(|m| t.rect.cut(m, cols));
                let z = limited_tile_values(t, parts, void.as_deref(), split, Transforms::Fastest)?;
                Ok(z.iter()
                    .enumerate()
                    .map(|(i, &z)| {
                        if void.as_ref().is_some_and(|m| m[i]) {
                            f64::NAN
                        } else {
                            sample_type.represent(z)
                        }
                    })
                    .collect())
            })
            .collect::<Result<_>>()?;
        for (t, w) in band.iter().zip(&written) {
            let mut acc = StatsAccumulator::default();
            for (&o, &v) in t.rect.cut(grid.values(), cols).iter().zip(w) {
                acc.add(o, v);
            }
            tiles.merge(&acc);
        }
        let band_rows = band[0].rect;
        for r in band_rows.r0..band_rows.r1 {
            for (t, w) in band.iter().zip(&written) {
                let row = &w[(r - t.rect.r0) * t.rect.cols()..][..t.rect.cols()];
                for (c, &v) in row.iter().enumerate() {
                    rows.add(grid.values()[r * cols + t.rect.c0 + c], v);
                }
            }
        }
    }
    Ok((rows.finish(), tiles.finish()))
}

/// The values of tile `t` of a lattice file ([`tile_values`]); under the file's curvature
/// limit, as its raster type holds them and limited within the tile
/// ([`crate::terrain::limit_curvature`], voids NaN), as the encoder measured them.
pub(crate) fn limited_tile_values(
    t: &LatticeTile,
    parts: &codec::Parts,
    void: Option<&[bool]>,
    split: bool,
    transforms: Transforms,
) -> Result<Vec<f64>> {
    let mut z = tile_values(t, parts.header.r, void, split, transforms)?;
    if let Some(limit) = parts.curvature {
        if let Some(m) = void {
            for (v, &m) in z.iter_mut().zip(m) {
                if m {
                    *v = f64::NAN;
                }
            }
        }
        crate::terrain::limit_curvature(&mut z, t.rect.cols(), parts.header.sample_type, limit);
    }
    Ok(z)
}

/// The tiles of a version-5 file in bands of one tile row (so a band's tiles are solved
/// in parallel and no more than a band is held).
fn tile_bands(lattice: &LatticeParts) -> Vec<&[LatticeTile]> {
    let per_row = lattice.layout.as_ref().map_or(1, |l| l.tile_grid().1);
    lattice.tiles.chunks(per_row).collect()
}

/// Consecutive `bands` taken together until a group holds at least `min` tiles (`len`
/// of a band): bands of few tiles leave threads idle, GEBCO's rows of 3 tiles on 2
/// threads one thread in three passes; a group holds fewer than `min` tiles and a band.
fn band_groups<B>(bands: Vec<B>, len: impl Fn(&B) -> usize, min: usize) -> Vec<Vec<B>> {
    let mut groups: Vec<Vec<B>> = Vec::new();
    let mut held = min;
    for b in bands {
        if held >= min {
            groups.push(Vec::new());
            held = 0;
        }
        held += len(&b);
        groups.last_mut().expect("a group was started").push(b);
    }
    groups
}

/// The cells of `win` of a version-5 file: each tile that reaches the window solved
/// (a band of tiles at a time, or a few bands when they hold few tiles, in parallel), its
/// cells in the window copied.
fn lattice_window(
    parts: &codec::Parts,
    win: Rect,
    transforms: Transforms,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<f64>> {
    let cols = parts.header.cols;
    let bands: Vec<Vec<&LatticeTile>> = tile_bands(&parts.lattice)
        .into_iter()
        .map(|b| b.iter().filter(|t| t.rect.meets(&win)).collect::<Vec<_>>())
        .filter(|b| !b.is_empty())
        .collect();
    let total: usize = bands.iter().map(Vec::len).sum();
    let mut out = vec![0.0; win.rows() * win.cols()];
    let mut done = 0;
    let threads = rayon::current_num_threads();
    for group in band_groups(bands, Vec::len, 2 * threads) {
        let band: Vec<&LatticeTile> = group.into_iter().flatten().collect();
        let split = band.len() < threads;
        let solved: Vec<Vec<f64>> = band
            .par_iter()
            .map(|t| {
                let void = parts.mask.as_ref().map(|m| t.rect.cut(m, cols));
                limited_tile_values(t, parts, void.as_deref(), split, transforms)
            })
            .collect::<Result<_>>()?;
        for (t, z) in band.iter().zip(solved) {
            if t.rect == win {
                return Ok(z);
            }
            let (c0, c1) = (t.rect.c0.max(win.c0), t.rect.c1.min(win.c1));
            for r in t.rect.r0.max(win.r0)..t.rect.r1.min(win.r1) {
                let src = (r - t.rect.r0) * t.rect.cols() + c0 - t.rect.c0;
                let dst = (r - win.r0) * win.cols() + c0 - win.c0;
                out[dst..dst + c1 - c0].copy_from_slice(&z[src..src + c1 - c0]);
            }
        }
        done += band.len();
        progress(done, total);
    }
    Ok(out)
}

/// Decodes a `.odtl` file under `limits`: the grid as solved (`f64`; voids NaN), the
/// original raster's metadata and the file's header (tiles in parallel on the current
/// rayon pool; the result does not depend on the number of threads).
///
/// ```
/// use odetlap::{compress, decompress_with, represent, Config, DecodeLimits, Grid, SampleType, Target};
///
/// let grid = Grid::from_fn(30, 30, |r, c| (r * 3 + c) as f64);
/// let config = Config::new(Target::MaxError(1.0))?.with_sample_type(SampleType::I16)?;
/// let d = decompress_with(&compress(&grid, &config)?, &DecodeLimits::default())?;
/// assert_eq!((d.header.rows, d.meta.sample_type), (30, SampleType::I16));
/// let written = represent(&d.grid, d.meta.sample_type); // as an int16 raster holds it
/// assert!(written.values().iter().all(|v| v.fract() == 0.0));
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// # Errors
/// [`Error::BadMagic`], [`Error::UnsupportedVersion`], [`Error::UnsupportedFeatures`],
/// [`Error::ResearchContainer`], [`Error::Truncated`], [`Error::Checksum`] and
/// [`Error::Corrupt`] for files this release does not read; [`Error::LimitExceeded`] for
/// a file past `limits`.
pub fn decompress(bytes: &[u8], limits: &DecodeLimits) -> Result<Decompressed> {
    decode(bytes, limits, None, Transforms::Fastest, &mut |_, _| {})
}

/// [`decompress`] with the lattice method's transforms on the FFT code path `transforms`
/// names instead of the fastest this CPU has: what a decoder on a CPU that takes that
/// path computes (slower; for checking that a file decodes within its error bound on
/// other CPUs too, as `docs/format.md` promises). Files of the other methods decode as
/// [`decompress`] does.
///
/// # Errors
/// As [`decompress`].
pub fn decompress_with_transforms(
    bytes: &[u8],
    limits: &DecodeLimits,
    transforms: Transforms,
) -> Result<Decompressed> {
    decode(bytes, limits, None, transforms, &mut |_, _| {})
}

/// [`decompress`] of the whole grid (`window` `None`) or of a window, calling
/// `progress(tiles solved, tiles to solve)` as tile rows finish (tiled files only).
///
/// ```
/// use odetlap::{compress, decompress_with_progress, Config, DecodeLimits, Grid, Target};
///
/// let grid = Grid::from_fn(1100, 60, |r, c| ((r / 3 + c) % 50) as f64); // 2 tiles
/// let file = compress(&grid, &Config::new(Target::MaxError(2.0))?)?;
/// let mut seen = Vec::new();
/// let d = decompress_with_progress(&file, &DecodeLimits::default(), None, &mut |done, all| seen.push((done, all)))?;
/// assert_eq!((d.grid.rows(), seen.last()), (1100, Some(&(2, 2))));
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// # Errors
/// As [`decompress`].
pub fn decompress_with_progress(
    bytes: &[u8],
    limits: &DecodeLimits,
    window: Option<Rect>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Decompressed> {
    decode(bytes, limits, window, Transforms::Fastest, progress)
}

/// Decodes the cells of `window` only: the same values as the same cells of
/// [`decompress`], computed from the tiles that reach the window. The returned metadata
/// is the file's; shift its georeferencing to the window's origin before writing it.
///
/// ```
/// use odetlap::{compress, decompress_window, decompress_with, Config, DecodeLimits, Grid, Rect, Target};
///
/// let grid = Grid::from_fn(60, 50, |r, c| ((r * 7 + c * 3) % 40) as f64);
/// let file = compress(&grid, &Config::new(Target::MaxError(2.0))?)?;
/// let limits = DecodeLimits::default();
/// let part = decompress_window(&file, &limits, Rect { r0: 10, c0: 20, r1: 14, c1: 25 })?.grid;
/// let all = decompress_with(&file, &limits)?.grid;
/// assert_eq!((part.rows(), part.cols()), (4, 5));
/// assert_eq!(part.get(1, 2), all.get(11, 22));
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// # Errors
/// As [`decompress`]; [`Error::InvalidInput`] when the window is empty or leaves the grid.
pub fn decompress_window(
    bytes: &[u8],
    limits: &DecodeLimits,
    window: Rect,
) -> Result<Decompressed> {
    decode(
        bytes,
        limits,
        Some(window),
        Transforms::Fastest,
        &mut |_, _| {},
    )
}

fn decode(
    bytes: &[u8],
    limits: &DecodeLimits,
    window: Option<Rect>,
    transforms: Transforms,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Decompressed> {
    let parts = codec::read(bytes, limits)?;
    let h = &parts.header;
    let win = checked_window(window, h)?;
    let mut values = lattice_window(&parts, win, transforms, progress)?;
    restore_voids(&mut values, parts.mask.as_deref(), win, h.cols);
    decompressed(values, win, parts.header, parts.georef)
}

/// The decoded cells `values` of `win` (voids NaN), with the file's header and
/// georeferencing, as a [`Decompressed`].
pub(crate) fn decompressed(
    values: Vec<f64>,
    win: Rect,
    header: Header,
    georef: Vec<crate::meta::GeoTag>,
) -> Result<Decompressed> {
    Ok(Decompressed {
        grid: Grid::new(win.rows(), win.cols(), values)?,
        meta: RasterMeta {
            sample_type: header.sample_type,
            nodata: header.nodata,
            georef,
        },
        header,
    })
}

/// `window`, or the whole grid, checked to be a non-empty part of the grid `h` names.
pub(crate) fn checked_window(window: Option<Rect>, h: &Header) -> Result<Rect> {
    let win = window.unwrap_or(Rect::whole(h.rows, h.cols));
    if win.r0 >= win.r1 || win.c0 >= win.c1 || win.r1 > h.rows || win.c1 > h.cols {
        return Err(Error::input(format!(
            "window rows {}..{}, columns {}..{} is empty or leaves the {}x{} grid",
            win.r0, win.r1, win.c0, win.c1, h.rows, h.cols
        )));
    }
    Ok(win)
}

/// NaN on the void cells of `values`, the cells of `win` of a grid `cols` wide.
pub(crate) fn restore_voids(values: &mut [f64], mask: Option<&[bool]>, win: Rect, cols: usize) {
    if let Some(mask) = mask {
        for (k, v) in values.iter_mut().enumerate() {
            let (r, c) = (win.r0 + k / win.cols(), win.c0 + k % win.cols());
            if mask[r * cols + c] {
                *v = f64::NAN;
            }
        }
    }
}
