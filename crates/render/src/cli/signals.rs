//! SIGINT / SIGTERM: the first one sets the render's cancel flag (the render
//! stops at the next tile row and the partial image is written); a second one
//! ends the process at once with the same status. The handler records which
//! signal came, for the exit status (130 / 143); ctrlc cannot tell them apart,
//! signal-hook can. No global state: the flags live in this value.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::Context as _;
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::flag;

use super::exit::Exit;

/// No signal seen yet (a value that is neither 130 nor 143).
const NONE: usize = 0;

pub struct Interrupts {
    /// Handed to the library as `RenderControl::cancel`.
    pub cancel: Arc<AtomicBool>,
    /// The exit code of the first signal seen, or `NONE`.
    status: Arc<AtomicUsize>,
}

impl Interrupts {
    /// Installs the handlers (for the rest of the process).
    pub fn install() -> anyhow::Result<Interrupts> {
        let cancel = Arc::new(AtomicBool::new(false));
        let status = Arc::new(AtomicUsize::new(NONE));
        for (signal, exit) in [(SIGINT, Exit::Interrupted), (SIGTERM, Exit::Terminated)] {
            let code = usize::from(exit.code());
            // Order matters: the shutdown action runs before `cancel` is set, so it
            // fires only from the second signal on (signal-hook's double Ctrl-C idiom).
            flag::register_conditional_shutdown(
                signal,
                i32::from(exit.code()),
                Arc::clone(&cancel),
            )
            .and_then(|_| {
                // Keep the first signal's code: a SIGTERM after a SIGINT exits
                // right away above anyway.
                flag::register_usize(signal, Arc::clone(&status), code)
            })
            .and_then(|_| flag::register(signal, Arc::clone(&cancel)))
            .with_context(|| format!("cannot install the handler of signal {signal}"))?;
        }
        Ok(Interrupts { cancel, status })
    }

    /// The status to exit with when a signal arrived.
    pub fn received(&self) -> Option<Exit> {
        match self.status.load(Ordering::SeqCst) {
            130 => Some(Exit::Interrupted),
            143 => Some(Exit::Terminated),
            _ => None,
        }
    }
}
