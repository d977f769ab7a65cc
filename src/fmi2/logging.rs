//! Logging of an instance: the sink trait the C boundary implements ([`LogSink`]), the model
//! description's log categories, and the switch fmi2SetDebugLogging sets. Errors and fatal errors
//! are always sent; other messages only when their category (or `logAll`) is on. The instance's
//! own logging methods are in `instance_log.rs`.

use super::machine::Status;
use super::vars::LOG_CATEGORIES;

/// Receives the log messages of an instance (the C boundary forwards them to the
/// environment's logger callback).
pub trait LogSink {
    /// One message; `category` is one of the model description's LogCategories.
    fn log(&self, status: Status, category: &str, message: &str);
}

/// A sink that drops every message.
pub struct NoLog;

impl LogSink for NoLog {
    fn log(&self, _status: Status, _category: &str, _message: &str) {}
}

pub(super) fn category_index(name: &str) -> Option<usize> {
    LOG_CATEGORIES.iter().position(|c| *c == name)
}

/// The log categories the instance writes to (names from the model description).
pub(super) const CAT_EVENTS: &str = "logEvents";
pub(super) const CAT_WARNING: &str = "logStatusWarning";
pub(super) const CAT_DISCARD: &str = "logStatusDiscard";
pub(super) const CAT_ERROR: &str = "logStatusError";
pub(super) const CAT_FATAL: &str = "logStatusFatal";
pub(super) const CAT_BACKLASH: &str = "logBacklash";
pub(super) const CAT_SOLVER: &str = "logSolver";

/// The category mask with every category on.
pub(super) fn all_cats() -> u32 {
    (1u32 << LOG_CATEGORIES.len()) - 1
}
