//! SIGINT / SIGTERM while `spot detect` runs: the first asks the run to stop
//! (no new frames; the output is closed and flushed; exit 130), a second one
//! exits at once (also 130), for when closing takes too long.
//!
//! Also SIGXFSZ: under a file-size limit (`ulimit -f`) the default action kills
//! the process in the middle of a row; with a handler installed the write fails
//! with `EFBIG` instead, and the sink cuts the file back to its last whole row.
//!
//! Signal handlers are installed through `signal-hook` (async-signal-safe flag
//! stores and `_exit`, and no `unsafe` here); on platforms without Unix
//! signals [`Interrupt::install`] returns a flag that is never set.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The exit code of a run stopped by SIGINT or SIGTERM (128 + SIGINT, as a
/// shell reports a process interrupted by Ctrl-C).
pub const INTERRUPTED_EXIT: i32 = 130;

/// Set once SIGINT or SIGTERM has arrived.
#[derive(Clone, Debug, Default)]
pub struct Interrupt(Arc<AtomicBool>);

impl Interrupt {
    /// A flag no signal sets (a run that cannot be interrupted).
    #[cfg(test)]
    pub fn never() -> Interrupt {
        Interrupt::default()
    }

    /// Installs the handlers for this process and returns the flag they set.
    pub fn install() -> std::io::Result<Interrupt> {
        let flag = Arc::new(AtomicBool::new(false));
        #[cfg(unix)]
        {
            use signal_hook::consts::{SIGINT, SIGTERM, SIGXFSZ};
            for signal in [SIGINT, SIGTERM] {
                // Order matters: the shutdown sees the flag as it was before
                // this signal, so it fires on the second signal only.
                signal_hook::flag::register_conditional_shutdown(
                    signal,
                    INTERRUPTED_EXIT,
                    Arc::clone(&flag),
                )?;
                signal_hook::flag::register(signal, Arc::clone(&flag))?;
            }
            signal_hook::flag::register(SIGXFSZ, Arc::new(AtomicBool::new(false)))?;
        }
        Ok(Interrupt(flag))
    }

    /// Whether the run should stop.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Sets the flag as a signal would (for tests).
    #[cfg(test)]
    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}
