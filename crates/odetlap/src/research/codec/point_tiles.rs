//! The point tiles of the research container's version 4 (the paper's tiled loop): the
//! `TILE` directory and one bzip2 stream of the tiles' points a square group of tiles
//! (`TGRP`). Each tile's points are kept in its core's cells.

use super::scheme::{self, PointScheme};
use crate::codec::bytes::{self, Reader, Writer};
use crate::codec::Header;
use crate::error::{Error, Result};
use crate::layout::{Layout, Tiling};
use crate::research::points::PointSet;

/// Version 4 puts the tiles of a square of about this many cells a side into one stream:
/// each stream of its own costs about 200 bytes of bzip2 tables and headers, so 1,120
/// 64-cell tiles of the GEBCO DEM took 221 KB more than their points alone.
const GROUP_CELLS: usize = 512;

/// A tile's points in its core's cells (row and column relative to the core's corner).
fn core_local(layout: &Layout, t: usize, set: &PointSet, cols: usize, z_step: f64) -> PointSet {
    let core = layout.core(t);
    let local: Vec<usize> = set
        .cells()
        .iter()
        .map(|&c| (c / cols - core.r0) * core.cols() + c % cols - core.c0)
        .collect();
    PointSet::new(local, set.quantised().to_vec(), z_step)
        .expect("a tile's cells stay ascending in its core")
}

/// Tile `t`'s points in global cells from its core-local ones.
fn from_core_local(
    layout: &Layout,
    t: usize,
    local: &PointSet,
    cols: usize,
    z_step: f64,
) -> Result<PointSet> {
    let core = layout.core(t);
    let cells = local
        .cells()
        .iter()
        .map(|&i| (core.r0 + i / core.cols()) * cols + core.c0 + i % core.cols())
        .collect();
    PointSet::new(cells, local.quantised().to_vec(), z_step)
}

/// Tiles a side of a version-4 group of `size`-cell tiles, and the groups down and across.
fn groups(layout: &Layout) -> (usize, usize, usize) {
    let g = (GROUP_CELLS / layout.tiling().size).max(1);
    let (tr, tc) = layout.tile_grid();
    (g, tr.div_ceil(g), tc.div_ceil(g))
}

/// The tiles of group `(a, b)`, in tile order.
fn group_tiles(layout: &Layout, g: usize, a: usize, b: usize) -> impl Iterator<Item = usize> {
    let (tr, tc) = layout.tile_grid();
    (a * g..((a + 1) * g).min(tr))
        .flat_map(move |i| (b * g..((b + 1) * g).min(tc)).map(move |j| i * tc + j))
}

/// The version-4 `TILE` directory and `TGRP` streams: the tiles of each square group are
/// coded as one bzip2 stream of their raw point columns, back to back in tile order.
pub(crate) fn encode_tile_groups(
    layout: &Layout,
    tiles: &[PointSet],
    cols: usize,
    scheme: PointScheme,
    z_step: f64,
) -> Result<(Vec<u8>, Vec<u8>)> {
    let t = layout.tiling();
    let (g, gr, gc) = groups(layout);
    let mut dir = Writer::default();
    dir.u32_of(t.size, "the tile size")?;
    dir.u32_of(t.margin, "the tile margin")?;
    dir.u32_of(tiles.len(), "the number of tiles")?;
    dir.u32_of(g, "the group size")?;
    for set in tiles {
        dir.u32_of(set.len(), "a tile's points")?;
    }
    let mut data = Vec::new();
    for a in 0..gr {
        for b in 0..gc {
            let mut raw = Vec::new();
            for i in group_tiles(layout, g, a, b).filter(|&i| !tiles[i].is_empty()) {
                let local = core_local(layout, i, &tiles[i], cols, z_step);
                raw.extend_from_slice(
                    &scheme::raw_columns(&local, layout.core(i).cols(), scheme).0,
                );
            }
            let stream = if raw.is_empty() {
                Vec::new()
            } else {
                bytes::bzip2(&raw)
            };
            dir.u32_of(stream.len(), "a group's stream")?;
            data.extend_from_slice(&stream);
        }
    }
    Ok((dir.buf, data))
}

/// The tiling at the head of a `TILE` directory and the tile count after it, checked
/// against the grid's layout; the reader is left after them.
fn read_layout<'a>(header: &Header, dir: &'a [u8]) -> Result<(Reader<'a>, Layout)> {
    let mut r = Reader::new(dir, "tile directory");
    let tiling = Tiling {
        size: r.u32()? as usize,
        margin: r.u32()? as usize,
    };
    let layout = Layout::new(header.rows, header.cols, tiling)
        .map_err(|e| Error::corrupt(format!("tile directory: {e}")))?;
    let count = r.u32()? as usize;
    if count != layout.count() {
        return Err(Error::corrupt(format!(
            "tile directory lists {count} tiles, the layout has {}",
            layout.count()
        )));
    }
    Ok((r, layout))
}

/// Reads the version-4 directory and streams of [`encode_tile_groups`].
pub(crate) fn decode_tile_groups(
    header: &Header,
    (scheme, z_step): (PointScheme, f64),
    dir: &[u8],
    data: &[u8],
) -> Result<(Layout, Vec<PointSet>)> {
    let (mut r, layout) = read_layout(header, dir)?;
    let count = layout.count();
    let (g, gr, gc) = groups(&layout);
    if r.u32()? as usize != g {
        return Err(Error::corrupt("tile directory: wrong group size"));
    }
    let mut counts = Vec::with_capacity(count);
    let mut total = 0usize;
    for t in 0..count {
        let n = r.u32()? as usize;
        let core = layout.core(t);
        if n > core.rows() * core.cols() {
            return Err(Error::corrupt(format!("tile {t}: {n} points")));
        }
        total += n;
        if total > header.points {
            return Err(Error::corrupt("tiles hold more points than the header"));
        }
        counts.push(n);
    }
    if total != header.points {
        return Err(Error::corrupt(
            "tile directory and header disagree on points",
        ));
    }
    let mut tiles: Vec<Option<PointSet>> = (0..count).map(|_| None).collect();
    let mut at = 0usize;
    for a in 0..gr {
        for b in 0..gc {
            let len = r.u32()? as usize;
            let members: Vec<usize> = group_tiles(&layout, g, a, b).collect();
            let n: usize = members.iter().map(|&t| counts[t]).sum();
            if (n == 0) != (len == 0) {
                return Err(Error::corrupt(format!(
                    "tile group ({a}, {b}): {n} points in {len} bytes"
                )));
            }
            let stream = data
                .get(at..at.saturating_add(len))
                .ok_or_else(|| Error::corrupt(format!("tile group ({a}, {b}): past the end")))?;
            at += len;
            let raw = if n == 0 {
                Vec::new()
            } else {
                bytes::bunzip2(
                    stream,
                    scheme::raw_bound(n).saturating_add(3 * members.len()),
                    "tile group",
                )?
            };
            let mut rd = Reader::new(&raw, "tile group");
            for &t in &members {
                let set = if counts[t] == 0 {
                    PointSet::new(Vec::new(), Vec::new(), z_step)?
                } else {
                    let core = layout.core(t);
                    let local = scheme::parse_points(
                        &mut rd,
                        counts[t],
                        core.rows(),
                        core.cols(),
                        scheme,
                        z_step,
                    )
                    .map_err(|e| Error::corrupt(format!("tile {t}: {e}")))?;
                    from_core_local(&layout, t, &local, header.cols, z_step)?
                };
                tiles[t] = Some(set);
            }
            if rd.remaining() != 0 {
                return Err(Error::corrupt(format!(
                    "tile group ({a}, {b}): trailing bytes"
                )));
            }
        }
    }
    if r.remaining() != 0 || at != data.len() {
        return Err(Error::corrupt("tile directory and streams disagree"));
    }
    let tiles = tiles
        .into_iter()
        .map(|t| t.expect("every tile is in one group"))
        .collect();
    Ok((layout, tiles))
}
