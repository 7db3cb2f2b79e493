//! `auvswarm prim` and `auvswarm hungarian`: one JSON request in (a file, or stdin), one JSON
//! response out on stdout; bad input exits with status 2 and one line on stderr.

use std::io::{Read, Write};
use std::path::Path;

use serde::Serialize;

use crate::algorithms::{parse_json, solve_hungarian, solve_prim};
use crate::core::error::SimError;

/// Runs `auvswarm prim` on the request at `input` (stdin when `None`); returns the exit status.
pub fn prim_command(input: Option<&Path>) -> i32 {
    run(input, |text| solve_prim(&parse_json(text)?))
}

/// Runs `auvswarm hungarian` on the request at `input` (stdin when `None`); returns the exit status.
pub fn hungarian_command(input: Option<&Path>) -> i32 {
    run(input, |text| solve_hungarian(&parse_json(text)?))
}

/// Exit status when the response cannot be encoded or written (e.g. a closed pipe).
const EXIT_OUTPUT_FAILED: i32 = 1;

fn run<R: Serialize>(input: Option<&Path>, solve: impl FnOnce(&str) -> Result<R, SimError>) -> i32 {
    let text = match read_input(input) {
        Ok(text) => text,
        Err(message) => return fail(&message),
    };
    let response = match solve(&text) {
        Ok(response) => response,
        Err(err) => return fail(&err.to_string()),
    };
    let json = match serde_json::to_string(&response) {
        Ok(json) => json,
        Err(err) => {
            eprintln!("error: cannot encode the response: {err}");
            return EXIT_OUTPUT_FAILED;
        }
    };
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{json}").and_then(|()| out.flush()) {
        Ok(()) => 0,
        Err(err) => {
            eprintln!("error: cannot write the response: {err}");
            EXIT_OUTPUT_FAILED
        }
    }
}

fn read_input(input: Option<&Path>) -> Result<String, String> {
    match input {
        Some(path) => std::fs::read_to_string(path)
            .map_err(|err| format!("{}: cannot read the request: {err}", path.display())),
        None => {
            let mut text = String::new();
            std::io::stdin()
                .read_to_string(&mut text)
                .map_err(|err| format!("stdin: cannot read the request: {err}"))?;
            Ok(text)
        }
    }
}

/// Prints `message` as the single stderr line the contract promises and returns status 2.
fn fail(message: &str) -> i32 {
    let one_line: String = message
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    eprintln!("error: {one_line}");
    super::EXIT_BAD_INPUT
}
