//! The one stop signal. SIGINT, SIGTERM and SIGHUP are caught once, in
//! `main`, into a [`Stop`] token that every command which moves the cell
//! hands to its runs: a stop ends the current cycle, switches the lamp off,
//! marks the run interrupted (resumable) and exits 130, and the scheduler
//! stops with it. A second signal ends the process at once (exit 130), for
//! an operator who cannot wait for a cycle whose parts do not answer: the
//! journal has every entry already (each reaches the OS before the cell
//! moves on), `planrun resume` scraps the specimen that was in the cell,
//! and the supply unit switches the lamp off at its keep-alive timeout.
//!
//! Only commands that move the cell catch the signals: the others (servers
//! such as `cell-sim`, measurements, reports) keep the default, so Ctrl-C
//! ends them at once.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once a stop signal has arrived; cheap to clone and to poll.
#[derive(Debug, Clone, Default)]
pub struct Stop(Arc<AtomicBool>);

impl Stop {
    /// Catches SIGINT, SIGTERM and SIGHUP into the token. The process can
    /// install one handler only, so `main` calls this once.
    pub fn install() -> Stop {
        let stop = Stop::default();
        let flag = stop.0.clone();
        let installed = ctrlc::set_handler(move || {
            if !flag.swap(true, Ordering::SeqCst) {
                eprintln!(
                    "planrun: stop requested: ending the current cycle, then the run (lamp off); it can be resumed (a second Ctrl-C ends at once)"
                );
            } else {
                // ctrlc runs this on a thread of its own, not in the signal
                // handler: exiting here is safe.
                eprintln!(
                    "planrun: second stop: ending at once, mid-cycle; the supply unit switches the lamp off at its keep-alive timeout; `planrun resume RUN` goes on (the specimen in the cell is scrapped)"
                );
                std::process::exit(i32::from(crate::exit::INTERRUPTED));
            }
        });
        if let Err(e) = installed {
            // Without the handler a signal ends the process at once; the
            // journal still tells which specimen was heated.
            eprintln!("planrun: cannot catch stop signals ({e}); Ctrl-C ends at once");
        }
        stop
    }

    /// A token that no signal sets (for commands that do not move the cell).
    pub fn never() -> Stop {
        Stop::default()
    }

    pub fn requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    #[cfg(test)]
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::Stop;

    #[test]
    fn a_clone_sees_the_request() {
        let stop = Stop::never();
        let seen_by_run = stop.clone();
        assert!(!seen_by_run.requested());
        stop.request();
        assert!(seen_by_run.requested());
    }
}
