//! A file's header and what it holds, whichever container it is: an `.odtl` file of
//! format 1, or (with the `research` feature) a research container.

use crate::codec::{self, DecodeLimits, Header, Metadata};
use crate::error::Result;
use crate::layout::Tiling;

/// What `odetlap info` shows: the header and the size of every part, as [`inspect`]
/// reads it (an example there).
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    /// The header.
    pub header: Header,
    /// Each section's tag and payload size in bytes, in file order.
    pub sections: Vec<(String, usize)>,
    /// Number of georeferencing tags.
    pub georef_tags: usize,
    /// Total file size in bytes.
    pub total_bytes: usize,
    /// For a tiled file: the tiling and the number of tiles.
    pub tiles: Option<(Tiling, usize)>,
    /// Per tile holding a lattice, in row-major order: cells between lattice rows and
    /// columns, and the quantisation step of the node values.
    pub lattice: Vec<(usize, usize, f64)>,
    /// Lattice nodes over all tiles.
    pub nodes: usize,
    /// Its metadata: the encoder, what it was asked to meet and the errors it measured,
    /// the caller's tags.
    pub metadata: Metadata,
    /// A research container's own fields (the `research` feature).
    #[cfg(feature = "research")]
    pub research: Option<crate::research::ResearchInfo>,
}

/// Reads the header of a file alone (magic, version, length, checksum and the header's
/// fields checked against `limits`), without decoding a section: what a caller that
/// knows the grid to expect (a zarr chunk's shape and type) checks before decoding.
///
/// ```
/// use odetlap::{compress, read_header, Config, DecodeLimits, Grid, SampleType, Target};
///
/// let grid = Grid::from_fn(30, 40, |r, c| (r * 2 + c) as f64);
/// let config = Config::new(Target::MaxError(1.0))?.with_sample_type(SampleType::I16)?;
/// let h = read_header(&compress(&grid, &config)?, &DecodeLimits::default())?;
/// assert_eq!((h.rows, h.cols, h.sample_type, h.format), (30, 40, SampleType::I16, (1, 0)));
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// # Errors
/// As [`crate::decompress_with`] for the header.
pub fn read_header(bytes: &[u8], limits: &DecodeLimits) -> Result<Header> {
    #[cfg(feature = "research")]
    if crate::research::container::is_research(bytes) {
        return Ok(crate::research::container::open(bytes, limits)?.0);
    }
    codec::read_header(bytes, limits)
}

/// Reads the header, section sizes, tiles and metadata of a file (no solve), with the
/// default [`DecodeLimits`].
///
/// ```
/// use odetlap::{compress, inspect, Config, Grid};
///
/// let grid = Grid::from_fn(50, 60, |r, c| (r as f64 / 3.0).sin() * 40.0 + c as f64);
/// let file = compress(&grid, &Config::default())?;
/// let info = inspect(&file)?;
/// assert_eq!((info.header.format, info.header.method.name()), ((1, 0), "lattice"));
/// assert_eq!(info.total_bytes, file.len());
/// assert_eq!(info.nodes, info.header.points);
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// # Errors
/// As [`crate::decompress_with`] for a damaged file.
pub fn inspect(bytes: &[u8]) -> Result<FileInfo> {
    #[cfg(feature = "research")]
    if crate::research::container::is_research(bytes) {
        let parts = crate::research::container::read(bytes, &DecodeLimits::default())?;
        let (info, tiles) = crate::research::container::info(&parts);
        return Ok(FileInfo {
            georef_tags: parts.georef.len(),
            total_bytes: bytes.len(),
            tiles,
            lattice: Vec::new(),
            nodes: 0,
            metadata: Metadata::default(),
            research: Some(info),
            header: parts.header,
            sections: parts.sections,
        });
    }
    let parts = codec::read(bytes, &DecodeLimits::default())?;
    let l = &parts.lattice;
    Ok(FileInfo {
        georef_tags: parts.georef.len(),
        total_bytes: bytes.len(),
        tiles: l.layout.as_ref().map(|l| (l.tiling(), l.count())),
        lattice: l
            .tiles
            .iter()
            .filter_map(|t| t.values.as_ref())
            .map(|v| (v.shape.sr, v.shape.sc, v.step))
            .collect(),
        nodes: parts.header.points,
        metadata: parts.metadata,
        #[cfg(feature = "research")]
        research: None,
        header: parts.header,
        sections: parts.sections,
    })
}

/// The cells (row-major indices, ascending) of the lattice nodes a file stores inside
/// its grid, over all tiles (no solve): for pictures of where the stored values are. A
/// research container's stored points with the `research` feature.
///
/// ```
/// use odetlap::{compress, inspect, node_cells, Config, DecodeLimits, Grid, Target};
///
/// let grid = Grid::from_fn(40, 40, |r, c| ((r / 3) * (c / 4)) as f64);
/// let file = compress(&grid, &Config::new(Target::MaxError(1.0))?)?;
/// let cells = node_cells(&file, &DecodeLimits::default())?;
/// assert_eq!(cells.len(), inspect(&file)?.nodes);
/// assert!(cells.windows(2).all(|w| w[0] < w[1]) && cells.iter().all(|&i| i < 40 * 40));
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// # Errors
/// As [`crate::decompress_with`] for a damaged file.
pub fn node_cells(bytes: &[u8], limits: &DecodeLimits) -> Result<Vec<usize>> {
    #[cfg(feature = "research")]
    if crate::research::container::is_research(bytes) {
        let parts = crate::research::container::read(bytes, limits)?;
        return Ok(parts.points.cells().to_vec());
    }
    let parts = codec::read(bytes, limits)?;
    let cols = parts.header.cols;
    let mut cells = Vec::new();
    for t in &parts.lattice.tiles {
        let Some(v) = &t.values else { continue };
        let s = v.shape;
        for i in 0..s.mr {
            for j in 0..s.mc {
                let (r, c) = s.node_cell(i, j);
                if r < t.rect.rows() && c < t.rect.cols() {
                    cells.push((t.rect.r0 + r) * cols + t.rect.c0 + c);
                }
            }
        }
    }
    cells.sort_unstable();
    Ok(cells)
}
