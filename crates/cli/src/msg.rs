//! Human messages on stderr, silenced by `-q` and extended by `-v`.
//! Machine output never goes through here: it goes to stdout or `-o`.

use std::fmt::Display;
use std::io::Write;
use std::sync::atomic::{AtomicU8, Ordering};

const QUIET: u8 = 0;
const NORMAL: u8 = 1;
const VERBOSE: u8 = 2;

static LEVEL: AtomicU8 = AtomicU8::new(NORMAL);

/// Sets the level from the global flags.
pub fn set_level(quiet: bool, verbose: bool) {
    let level = match (quiet, verbose) {
        (true, _) => QUIET,
        (false, true) => VERBOSE,
        (false, false) => NORMAL,
    };
    LEVEL.store(level, Ordering::Relaxed);
}

/// Whether `-v` was given.
pub fn verbose() -> bool {
    LEVEL.load(Ordering::Relaxed) >= VERBOSE
}

/// Whether `-q` was given.
pub fn quiet() -> bool {
    LEVEL.load(Ordering::Relaxed) == QUIET
}

/// A note shown with `-v` only.
pub fn info(message: impl Display) {
    if verbose() {
        let _ = writeln!(std::io::stderr(), "vbhas: {message}");
    }
}

/// A warning shown unless `-q`.
pub fn warn(message: impl Display) {
    if LEVEL.load(Ordering::Relaxed) >= NORMAL {
        let _ = writeln!(std::io::stderr(), "vbhas: warning: {message}");
    }
}
