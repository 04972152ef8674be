//! The interrupt: the flag a run checks before each SPG step, set by the first SIGINT or
//! SIGTERM once the program has installed the handler; a second signal exits at once.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set by the first SIGINT / SIGTERM (once [`install_interrupt_handler`] ran): runs stop at
/// their next SPG step and write what they reached. A second signal exits at once.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// The exit code of an interrupted `spg run` (128 + SIGINT).
pub const INTERRUPTED_EXIT_CODE: i32 = 130;

/// What the first interrupt says (a command that serves rather than runs says so instead).
static ON_INTERRUPT: std::sync::Mutex<&str> = std::sync::Mutex::new(
    "interrupted: finishing the outputs of what was reached (again to quit at once)",
);

/// Installs the SIGINT / SIGTERM handler that sets [`STOP`].
pub fn install_interrupt_handler() {
    // Installing twice (a second `run` in one process) is refused by ctrlc: the first handler
    // stays, which is what is wanted.
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            std::process::exit(INTERRUPTED_EXIT_CODE);
        }
        let message = *ON_INTERRUPT.lock().unwrap_or_else(|e| e.into_inner());
        eprintln!("{message}");
    });
}

/// [`install_interrupt_handler`], the first interrupt saying `message`.
pub fn install_interrupt_handler_saying(message: &'static str) {
    *ON_INTERRUPT.lock().unwrap_or_else(|e| e.into_inner()) = message;
    install_interrupt_handler();
}
