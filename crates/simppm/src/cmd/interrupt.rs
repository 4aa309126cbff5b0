//! Termination signals during a render: the first SIGINT, SIGTERM or SIGHUP
//! asks the render to stop after its pass and write the image and state;
//! more of them (batch systems and wrappers such as `timeout` signal whole
//! process groups, so one request often arrives twice) change nothing. Only
//! an explicit second Ctrl-C, from a terminal and at least [`GRACE`] after
//! the first signal, abandons the final write, and says so.

use anyhow::{Context, Result};
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::iterator::Signals;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long after the first signal a second Ctrl-C may abandon the final
/// write (duplicates of one request arrive within milliseconds).
pub(crate) const GRACE: Duration = Duration::from_secs(2);

/// The stop request of a render: which signal asked first, if any.
#[derive(Debug)]
pub(crate) struct Interrupt {
    /// The first signal's number, 0 while none came.
    first: Arc<AtomicI32>,
}

impl Interrupt {
    /// Catches SIGINT, SIGTERM and SIGHUP from now on (their default, to
    /// end the process at once, no longer applies).
    pub(crate) fn install() -> Result<Self> {
        let first = Arc::new(AtomicI32::new(0));
        let mut signals =
            Signals::new([SIGINT, SIGTERM, SIGHUP]).context("cannot catch the termination signals")?;
        let seen = first.clone();
        // Ctrl-C from a terminal comes with a terminal on stdin; a wrapper's
        // or a batch system's signals need not.
        let terminal = std::io::stdin().is_terminal();
        std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                let mut since: Option<Instant> = None;
                for signal in signals.forever() {
                    let elapsed = since.map(|t| t.elapsed());
                    match respond(signal, elapsed, terminal) {
                        Response::Stop => {
                            since = Some(Instant::now());
                            seen.store(signal, Ordering::SeqCst);
                            eprintln!(
                                "simppm: {}: stopping after this pass, then writing the image and state{}",
                                name(signal),
                                if terminal {
                                    " (Ctrl-C again, after 2 s, abandons the write)"
                                } else {
                                    ""
                                }
                            );
                        }
                        Response::Abandon => {
                            eprintln!(
                                "simppm: Ctrl-C again: abandoning the final write; the image and state \
                                 hold the last periodic write (if any)"
                            );
                            std::process::exit(130);
                        }
                        Response::Ignore => {}
                    }
                }
            })
            .context("cannot start the signal thread")?;
        Ok(Self { first })
    }

    /// Whether a signal asked the render to stop.
    pub(crate) fn requested(&self) -> bool {
        self.first.load(Ordering::SeqCst) != 0
    }

    /// The exit status of a render stopped by a signal, whichever it was:
    /// 130 (as for Ctrl-C); `None` when none came.
    pub(crate) fn exit_code(&self) -> Option<i32> {
        self.requested().then_some(130)
    }
}

/// What a signal does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Response {
    /// The first: stop after this pass and write.
    Stop,
    /// A duplicate of the request being honoured: nothing.
    Ignore,
    /// An explicit second Ctrl-C: exit without the final write.
    Abandon,
}

/// The response to `signal`, `since_first` after the first signal (`None`
/// for the first), with a terminal on stdin or not.
fn respond(signal: i32, since_first: Option<Duration>, terminal: bool) -> Response {
    match since_first {
        None => Response::Stop,
        Some(t) if signal == SIGINT && terminal && t >= GRACE => Response::Abandon,
        Some(_) => Response::Ignore,
    }
}

fn name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT (Ctrl-C)",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_late_second_ctrl_c_from_a_terminal_abandons_the_write() {
        let late = Some(GRACE + Duration::from_millis(1));
        let soon = Some(Duration::from_millis(5));
        for s in [SIGINT, SIGTERM, SIGHUP] {
            assert_eq!(respond(s, None, true), Response::Stop);
            assert_eq!(respond(s, None, false), Response::Stop);
            assert_eq!(respond(s, soon, true), Response::Ignore);
        }
        assert_eq!(respond(SIGINT, late, true), Response::Abandon);
        // Duplicates from wrappers and batch systems, however late.
        assert_eq!(respond(SIGINT, late, false), Response::Ignore);
        assert_eq!(respond(SIGTERM, late, true), Response::Ignore);
        assert_eq!(respond(SIGHUP, late, true), Response::Ignore);
    }
}
