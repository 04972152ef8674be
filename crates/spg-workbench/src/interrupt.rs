//! The interrupt: the flag a run checks before each SPG step. The program sets it from its
//! SIGINT / SIGTERM handler (the library installs no handler); Python and the tests set it
//! themselves.

use std::sync::atomic::AtomicBool;

/// Set by an interrupt: runs stop at their next SPG step and write what they reached.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// The exit code of an interrupted `spg run` (128 + SIGINT).
pub const INTERRUPTED_EXIT_CODE: i32 = 130;
