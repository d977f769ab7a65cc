//! The instance's logging: the category switch of fmi2SetDebugLogging, the log helpers and the
//! backlash contact-change messages (the sink and the categories are in [`super::logging`]).

use super::instance::Instance;
use super::logging::{all_cats, category_index, CAT_BACKLASH, CAT_EVENTS};
use super::machine::{Fail, FmiResult, Func, Status};
use super::vars::LOG_CATEGORIES;

impl Instance {
    /// Whether messages of `cat` are on (by themselves or through `logAll`).
    pub(super) fn cat_enabled(&self, cat: &str) -> bool {
        if self.log_cats == 0 {
            return false;
        }
        let all = category_index("logAll").map_or(0, |i| 1u32 << i);
        category_index(cat).is_some_and(|i| self.log_cats & ((1u32 << i) | all) != 0)
    }

    /// Sends one message: errors and fatal errors always, others when their category is on.
    pub fn log(&self, status: Status, category: &str, message: &str) {
        if matches!(status, Status::Error | Status::Fatal) || self.cat_enabled(category) {
            self.sink.log(status, category, message);
        }
    }

    /// Logs an event (category logEvents); the message is built only when the category is on.
    pub(super) fn log_event(&self, msg: impl FnOnce() -> String) {
        if self.cat_enabled(CAT_EVENTS) {
            self.sink.log(Status::Ok, CAT_EVENTS, &msg());
        }
    }

    /// fmi2SetDebugLogging: `categories` empty = all categories.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        self.run(Func::SetDebugLogging, |s| {
            s.set_debug_logging_inner(on, categories)
        })
    }

    /// Body of [`Instance::set_debug_logging`].
    pub(super) fn set_debug_logging_inner(&mut self, on: bool, categories: &[&str]) -> FmiResult {
        if categories.is_empty() {
            self.log_cats = if on { all_cats() } else { 0 };
            return Ok(Status::Ok);
        }
        let mut cats = self.log_cats;
        for c in categories {
            let i = category_index(c).ok_or_else(|| {
                Fail::error(format!(
                    "unknown log category {c:?}; the categories are {}",
                    LOG_CATEGORIES.join(", ")
                ))
            })?;
            if on {
                cats |= 1 << i;
            } else {
                cats &= !(1 << i);
            }
        }
        self.log_cats = cats;
        Ok(Status::Ok)
    }

    /// Logs the mesh contact changes of a step (category logBacklash): `before`/`after` are the
    /// (sun, ring) contact states per planet, at the step start and at its end `t`.
    pub(super) fn log_contact_changes(&self, before: &[(i32, i32)], after: &[(i32, i32)], t: f64) {
        let name = |c: i32| match c {
            1 => "drive flank",
            -1 => "coast flank",
            _ => "gap",
        };
        for (i, (b, a)) in before.iter().zip(after).enumerate() {
            if b.0 != a.0 {
                self.sink.log(
                    Status::Ok,
                    CAT_BACKLASH,
                    &format!(
                        "t = {t}: sun mesh {}: {} -> {}",
                        i + 1,
                        name(b.0),
                        name(a.0)
                    ),
                );
            }
            if b.1 != a.1 {
                self.sink.log(
                    Status::Ok,
                    CAT_BACKLASH,
                    &format!(
                        "t = {t}: ring mesh {}: {} -> {}",
                        i + 1,
                        name(b.1),
                        name(a.1)
                    ),
                );
            }
        }
    }
}
