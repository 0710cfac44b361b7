//! Ctrl-C: the first stops renders at their next wave (they still write what they have);
//! a second exits at once, unless outputs are being written.

use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};

use super::EXIT_INTERRUPTED;

/// Set by Ctrl-C.
static STOP: AtomicBool = AtomicBool::new(false);
/// Set while the outputs are written, which a second Ctrl-C then no longer cuts short.
static WRITING: AtomicBool = AtomicBool::new(false);

/// Installs the handler (once) and returns the flag it raises.
pub(super) fn stop_flag() -> &'static AtomicBool {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Exiting while outputs are written would leave a temporary file behind.
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) && !WRITING.load(Ordering::SeqCst) {
                std::process::exit(EXIT_INTERRUPTED);
            }
        });
    });
    &STOP
}

/// From now on a second Ctrl-C waits for the outputs to be written.
pub(super) fn writing_outputs() {
    WRITING.store(true, Ordering::SeqCst);
}
