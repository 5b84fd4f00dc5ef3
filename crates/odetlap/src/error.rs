//! Errors of the `odetlap` library: one enum, lowercase messages that carry the bad value.

use std::fmt;

/// Result alias of this crate (an example at [`Error`]).
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong in the library.
///
/// ```
/// use odetlap::{decompress, DecodeLimits, Error};
///
/// assert!(matches!(decompress(b"not a file"), Err(Error::BadMagic)));
/// let file = odetlap::compress(&odetlap::Grid::from_fn(40, 40, |r, c| (r * c) as f64), &odetlap::Config::default())?;
/// assert!(matches!(decompress(&file[..file.len() - 1]), Err(Error::Truncated(_))));
/// let small = DecodeLimits::default().with_max_cells(100);
/// let e = odetlap::decompress_with(&file, &small).unwrap_err();
/// assert!(matches!(e, Error::LimitExceeded { .. }));
/// println!("{e}"); // lowercase, with the value and how to raise the limit
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A configuration value is out of its allowed range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// The input grid cannot be compressed (too small, all void, ...).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// The bytes do not start with the `.odtl` magic.
    #[error("not an odetlap file (bad magic bytes)")]
    BadMagic,
    /// The file's format version is not one this release decodes (a later minor version
    /// is a file of a newer release).
    #[error("unsupported odetlap format version {found} (this release reads {supported}; a newer release may read it)")]
    UnsupportedVersion {
        /// Version read from the file, as `major.minor`.
        found: String,
        /// Versions this release reads.
        supported: &'static str,
    },
    /// A research container (the paper's or the fitted method's points), which a build
    /// without the `research` feature does not read.
    #[error("a research container (the paper's or the fitted method's points), not an .odtl file: a build with the research feature reads it")]
    ResearchContainer,
    /// The file needs features (the bits of its header's required-features field) this
    /// release does not know.
    #[error("the file needs format features {0:#x} this release does not know (a newer release may read it)")]
    UnsupportedFeatures(u64),
    /// The file ends before a structure it announces.
    #[error("truncated file: {0}")]
    Truncated(String),
    /// The CRC32 stored in the file does not match its contents.
    #[error("checksum mismatch: stored {stored:08x}, computed {computed:08x} (file is corrupt)")]
    Checksum {
        /// CRC32 stored in the file.
        stored: u32,
        /// CRC32 computed over the file.
        computed: u32,
    },
    /// The file is structurally invalid.
    #[error("corrupt file: {0}")]
    Corrupt(String),
    /// A limit from [`crate::DecodeLimits`] would be exceeded: which one, and a message
    /// that names the field to raise.
    #[error("limit exceeded: {message}")]
    LimitExceeded {
        /// The limit.
        limit: Limit,
        /// What the file asks for against the limit.
        message: String,
    },
    /// The linear solver failed.
    #[error("solver failed: {0}")]
    Solver(String),
}

impl Error {
    pub(crate) fn config(msg: impl fmt::Display) -> Self {
        Error::InvalidConfig(msg.to_string())
    }
    pub(crate) fn input(msg: impl fmt::Display) -> Self {
        Error::InvalidInput(msg.to_string())
    }
    pub(crate) fn corrupt(msg: impl fmt::Display) -> Self {
        Error::Corrupt(msg.to_string())
    }
}

/// Which decoder limit a file is past ([`Error::LimitExceeded`]).
///
/// ```
/// use odetlap::{compress, decompress_with, Config, DecodeLimits, Error, Grid, Limit};
///
/// let file = compress(&Grid::from_fn(50, 50, |r, c| (r + c) as f64), &Config::default())?;
/// let small = DecodeLimits { max_cells: 1000, ..DecodeLimits::default() };
/// match decompress_with(&file, &small) {
///     Err(Error::LimitExceeded { limit: Limit::Cells, message }) => assert!(message.contains("max_cells")),
///     other => panic!("{other:?}"),
/// }
/// # Ok::<(), odetlap::Error>(())
/// ```
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// [`crate::DecodeLimits::max_cells`].
    Cells,
    /// [`crate::DecodeLimits::max_memory`].
    Memory,
    /// [`crate::DecodeLimits::max_solve_cells`].
    SolveCells,
    /// The machine's address space (no limit raises it).
    AddressSpace,
}

impl Error {
    /// [`Error::LimitExceeded`] of `limit` with `message`.
    pub(crate) fn limit(limit: Limit, message: impl Into<String>) -> Self {
        Error::LimitExceeded {
            limit,
            message: message.into(),
        }
    }
}
