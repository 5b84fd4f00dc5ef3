//! Status codes, the thread's last error message, and the guard that keeps every panic
//! on this side of the boundary.

use std::cell::RefCell;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// What a call gave. `ODTL_STATUS_OK` is 0; for any other, `odtl_last_error` says why.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OdtlStatus {
    /// Done.
    Ok = 0,
    /// A null pointer, a buffer too small, a window outside the grid, a setting out of
    /// range.
    InvalidArgument = 1,
    /// Not an `.odtl` file (its first bytes are not the magic).
    NotOdtl = 2,
    /// An `.odtl` file this release does not read: a newer format version, a feature it
    /// does not know, a research container.
    Unsupported = 3,
    /// A damaged file: truncated, its checksum wrong, its structure invalid.
    Corrupt = 4,
    /// The file asks for more than the limits allow (cells, memory).
    LimitExceeded = 5,
    /// The grid handed to `odtl_compress` cannot be compressed (no valid cell, an
    /// infinite value, a nodata value its type cannot hold).
    InvalidInput = 6,
    /// Anything else: the solver failed, or a bug (a panic, caught).
    Failed = 7,
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Records `message` as this thread's last error and returns `status`.
pub(crate) fn fail(status: OdtlStatus, message: impl std::fmt::Display) -> OdtlStatus {
    let text = message.to_string().replace('\0', " ");
    LAST_ERROR.with(|e| *e.borrow_mut() = CString::new(text).unwrap_or_default());
    status
}

/// The status of a library error, its message recorded.
pub(crate) fn from_error(e: &odetlap::Error) -> OdtlStatus {
    use odetlap::Error;
    let status = match e {
        Error::InvalidConfig(_) => OdtlStatus::InvalidArgument,
        Error::InvalidInput(_) => OdtlStatus::InvalidInput,
        Error::BadMagic => OdtlStatus::NotOdtl,
        Error::UnsupportedVersion { .. }
        | Error::UnsupportedFeatures(_)
        | Error::ResearchContainer => OdtlStatus::Unsupported,
        Error::Truncated(_) | Error::Checksum { .. } | Error::Corrupt(_) => OdtlStatus::Corrupt,
        Error::LimitExceeded { .. } => OdtlStatus::LimitExceeded,
        _ => OdtlStatus::Failed,
    };
    fail(status, e)
}

/// Runs `f`, turning a panic into `ODTL_STATUS_FAILED` with its message: no unwinding
/// crosses into the caller's frames.
pub(crate) fn guard(f: impl FnOnce() -> OdtlStatus) -> OdtlStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(status) => {
            if status == OdtlStatus::Ok {
                fail(OdtlStatus::Ok, "");
            }
            status
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            fail(
                OdtlStatus::Failed,
                format!("internal error (a bug): {what}"),
            )
        }
    }
}

/// The message of the last call on this thread that did not return `ODTL_STATUS_OK`
/// (empty after one that did): UTF-8, NUL-terminated, owned by the library and valid
/// until the next call on this thread.
#[no_mangle]
pub extern "C" fn odtl_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}
