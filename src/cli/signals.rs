//! SIGINT and SIGTERM: the first asks the run to stop (it sets the process's stop
//! token, [`Stop::process`], which the long loops poll; they end through the normal
//! error path, which removes what they were writing); a second, or the first for a
//! command that does not poll, removes what is being written and exits at once with
//! 128 + the signal.

use anyhow::{Context, Result};
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

use pendubot_core::cancel::{self, Interrupted, Stop};

/// How long a polling command has to stop by itself after the first signal (a blocked
/// write, e.g. to a FIFO nobody reads, never reaches a poll).
const GRACE: std::time::Duration = std::time::Duration::from_secs(3);

/// Installs the handlers; `polls` says whether the command polls the stop token itself.
pub fn install(polls: bool) -> Result<()> {
    let mut signals = Signals::new([SIGINT, SIGTERM]).context("cannot install the Ctrl+C handler")?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for signal in signals.forever() {
                if Stop::process().request(signal) && polls {
                    std::thread::spawn(move || {
                        std::thread::sleep(GRACE);
                        exit_now(signal);
                    });
                } else {
                    exit_now(signal);
                }
            }
        })
        .context("cannot start the signal thread")?;
    Ok(())
}

/// Removes what is being written and ends the process, without unwinding the other
/// threads (which may be inside a GPU driver). What could not be removed is named first.
fn exit_now(signal: i32) -> ! {
    let held = cancel::remove_all_and_hold();
    let first = match Stop::process().check() {
        Err(Interrupted::Signal(first)) => first,
        Ok(()) | Err(Interrupted::Cancelled) => signal,
    };
    let mut text = String::new();
    for left in &held.left_behind {
        text += &format!("error: {left}\n");
    }
    text += &format!("error: {}\n", Interrupted::Signal(first));
    super::say(text);
    signal_hook::low_level::exit(128 + first)
}
