//! The headless command line: one function per subcommand, called by `main`.

pub mod figures;
pub mod graph;
pub mod plots;
pub mod run;

/// Exit status for bad input (the message goes to stderr on one line).
pub const EXIT_BAD_INPUT: i32 = 2;
