//! Progress for long work: indicatif bars on a terminal, and where stderr is not one (a log file
//! of a background run, a CI job), where the bars hide, one plain line per milestone instead.

use std::io::IsTerminal;

/// Prints `line` on stderr when progress is wanted and stderr is not a terminal (a terminal
/// shows the bars instead).
pub fn milestone(show: bool, line: &str) {
    if show && !std::io::stderr().is_terminal() {
        eprintln!("{line}");
    }
}
