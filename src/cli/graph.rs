//! `auvswarm prim` and `auvswarm hungarian`: one JSON request in, one JSON response out.

use std::path::Path;

/// Runs `auvswarm prim` on the request at `input` (stdin when `None`); returns the exit status.
pub fn prim_command(_input: Option<&Path>) -> i32 {
    eprintln!("prim: not built yet");
    super::EXIT_BAD_INPUT
}

/// Runs `auvswarm hungarian` on the request at `input` (stdin when `None`); returns the exit status.
pub fn hungarian_command(_input: Option<&Path>) -> i32 {
    eprintln!("hungarian: not built yet");
    super::EXIT_BAD_INPUT
}
