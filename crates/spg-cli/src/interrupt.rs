//! The program's SIGINT / SIGTERM handler: the first signal sets the library's
//! [`STOP`] (runs stop at their next SPG step and write what they reached), a second exits at
//! once.

use std::sync::atomic::Ordering;

pub use spg_workbench::interrupt::{INTERRUPTED_EXIT_CODE, STOP};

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
