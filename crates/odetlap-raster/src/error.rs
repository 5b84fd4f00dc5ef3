//! Errors of the raster readers and writers.

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, RasterError>;

/// What can go wrong reading or writing a raster.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RasterError {
    /// The format could not be told from the bytes or the name.
    #[error(
        "unknown raster format (expected .tif, .hgt, .asc, .bil/.bip/.bsq, .dt0-.dt2 or .dem): {0}"
    )]
    UnknownFormat(String),
    /// The file is not valid in its format.
    #[error("invalid {format}: {message}")]
    Format {
        /// Format name.
        format: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The file is valid but uses a feature this crate does not read or write.
    #[error("unsupported {format}: {message}")]
    Unsupported {
        /// Format name.
        format: &'static str,
        /// What is not supported.
        message: String,
    },
    /// The TIFF decoder or encoder failed.
    #[error("TIFF: {0}")]
    Tiff(#[from] tiff::TiffError),
    /// The core rejected the grid.
    #[error(transparent)]
    Core(#[from] odetlap::Error),
}

impl RasterError {
    pub(crate) fn format(format: &'static str, message: impl Into<String>) -> Self {
        RasterError::Format {
            format,
            message: message.into(),
        }
    }
    pub(crate) fn unsupported(format: &'static str, message: impl Into<String>) -> Self {
        RasterError::Unsupported {
            format,
            message: message.into(),
        }
    }
}
