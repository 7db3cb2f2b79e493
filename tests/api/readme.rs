//! The README's examples, replayed against a real server, so that what it shows is what the
//! server does.
//!
//! Replayed, in README order, from its code blocks (indented or fenced):
//! * `curl` commands (after an optional `$ ` prompt; a trailing `\` continues the line),
//!   parsed into a reqwest request: `-X`, `-H`, `-d`, `-d @file`, `-s`, `-S`, `-i`, `-I`,
//!   `-o file`, `> file` and `| head -N`, with `localhost:8080` replaced by the test
//!   server's address. `-d @file` reads a file an earlier example wrote, or else the
//!   repository's file.
//! * `ID=...` binds `$ID` to the session created by the last replayed example that created
//!   one. `$TOKEN` and `$AUVSWARM_TOKEN` are any text: the test server has no token set.
//! * `SWEEP=...` binds `$SWEEP` to the sweep created by the last example that created one,
//!   and waits (bounded) until that sweep has finished, as a reader waits before reading
//!   its results.
//! * `$ websocat URL` and the frames below it: a frame whose `type` is a client frame's is
//!   sent once every server frame shown above it has arrived; each server frame shown must
//!   match one the server sent, in any order (frames the README leaves out are skipped).
//!
//! The answer an example documents (the lines under a `$ ` command, or a trailing `# ...`
//! comment and the `# ` lines right below it: `HTTP/1.1 201 Created`, headers, JSON) is
//! checked: the status (the one shown, else the one of the error `code` shown, else any
//! 2xx), each header shown, and the JSON's shape: the same keys (only those shown when the
//! object shows `…`), the same types, arrays by their first element, and equal values for
//! the keys in [`CONSTANT_KEYS`]. Numbers are never compared, since they move with the
//! model; UUIDs are masked, since they are random; `…` (or `...`) stands for left-out
//! members, elements, values or the end of a string.
//!
//! Skipped, by rule: every other command must start with a program of [`NOT_HTTP`], each
//! with the reason it cannot run here. Any other program fails the test, so a new kind of
//! example is never skipped silently.
//!
//! The sessions the examples create are deleted at the end; every request and every wait
//! for a frame has a timeout. `AUVSWARM_README_SHOW=1` prints each real answer, to paste
//! into the README when it has to change.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use auvswarm::api::ErrorCode;
use futures_util::{SinkExt, StreamExt};
use serde_json::Value;
use tokio_tungstenite::tungstenite::Message;

use crate::helpers::{TestApp, WAIT, spawn_app};

/// Keys whose documented strings and booleans must equal the server's (codes, states,
/// kinds, frame types, flags), wherever they appear.
const CONSTANT_KEYS: &[&str] = &[
    "code", "state", "status", "kind", "type", "command", "cause", "source", "action", "injected",
    "applied", "scenario", "name",
];

/// Programs whose examples are not replayed, and why.
const NOT_HTTP: &[(&str, &str)] = &[
    (
        "cargo",
        "builds, tests, benchmarks and runs the CLI: tests/cli runs the CLI",
    ),
    ("auvswarm", "the CLI: tests/cli runs it"),
    ("cd", "the browser test's Node commands: tests/browser"),
    ("echo", "input piped into the CLI: tests/cli"),
];

/// Frame types a client sends (api/websocket.md); every other type is the server's.
const CLIENT_FRAMES: &[&str] = &["subscribe", "inject", "control", "ping"];

/// The address the README's examples talk to.
const README_HOSTS: &[&str] = &["localhost:8080", "127.0.0.1:8080"];

/// Frames read while looking for one the README shows, at most.
const MAX_FRAMES_READ: usize = 400;

fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).expect("README.md")
}

#[tokio::test]
async fn the_readme_examples_run_as_shown() {
    let items = parse_items(&readme());
    let app = spawn_app().await;
    let client = reqwest::Client::builder()
        .timeout(WAIT)
        // curl does not follow redirects without -L.
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let mut ctx = Replay {
        app: &app,
        client,
        vars: BTreeMap::from([
            ("TOKEN".to_owned(), "any-token".to_owned()),
            ("AUVSWARM_TOKEN".to_owned(), "any-token".to_owned()),
        ]),
        files: BTreeMap::new(),
        last_created: None,
        created: Vec::new(),
        last_sweep: None,
        show: std::env::var_os("AUVSWARM_README_SHOW").is_some(),
    };
    let mut failures = Vec::new();
    let (mut curls, mut streams, mut skipped) = (0, 0, 0);
    for item in &items {
        let outcome = match item {
            Item::Curl {
                no,
                command,
                answer,
            } => {
                curls += 1;
                ctx.curl(command, answer).await.map_err(|e| (*no, e))
            }
            Item::BindSweep { no } => ctx.bind_sweep().await.map_err(|e| (*no, e)),
            Item::BindId { no } => match &ctx.last_created {
                Some(id) => {
                    ctx.vars.insert("ID".to_owned(), id.clone());
                    Ok(())
                }
                None => Err((*no, "ID= before any example created a session".to_owned())),
            },
            Item::Stream {
                no,
                command,
                frames,
            } => {
                streams += 1;
                ctx.stream(*no, command, frames).await
            }
            Item::Skipped { no, program } => {
                skipped += 1;
                if NOT_HTTP.iter().any(|(p, _)| p == program) {
                    Ok(())
                } else {
                    Err((
                        *no,
                        format!("`{program}` is neither replayed nor in NOT_HTTP with a reason"),
                    ))
                }
            }
            Item::Malformed { no, reason } => Err((*no, reason.clone())),
        };
        if let Err((no, e)) = outcome {
            failures.push(format!("README.md:{no}: {e}"));
        }
    }
    for id in std::mem::take(&mut ctx.created) {
        // Deleted already by an example, or still there: either way gone after this.
        let _ = ctx
            .client
            .delete(app.url(&format!("/v1/sessions/{id}")))
            .send()
            .await;
    }
    // A parser that found nothing would pass vacuously.
    assert!(
        curls >= 30 && streams >= 1 && skipped >= 5,
        "found {curls} curl examples, {streams} stream examples, {skipped} skipped commands"
    );
    assert!(
        failures.is_empty(),
        "{} of the README's examples do not do what it shows:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------
// The README's code blocks and the examples in them
// ---------------------------------------------------------------------------------------

/// One line of a code block: its README line number and its text without the indentation.
#[derive(Debug, Clone)]
struct Line {
    no: usize,
    text: String,
}

#[derive(Debug)]
enum Item {
    /// A curl command (continuation lines joined) and the answer lines shown with it.
    Curl {
        no: usize,
        command: String,
        answer: Vec<Line>,
    },
    /// `ID=...`.
    BindId { no: usize },
    /// `SWEEP=...`.
    BindSweep { no: usize },
    /// `websocat URL` and the frames shown under it.
    Stream {
        no: usize,
        command: String,
        frames: Vec<Line>,
    },
    /// A command of another program.
    Skipped { no: usize, program: String },
    /// A block this test cannot read.
    Malformed { no: usize, reason: String },
}

/// The indented and the fenced code blocks, in order.
fn code_blocks(readme: &str) -> Vec<Vec<Line>> {
    let mut blocks = Vec::new();
    let mut current: Vec<Line> = Vec::new();
    let (mut fenced, mut indented, mut previous_blank) = (false, false, true);
    for (i, raw) in readme.lines().enumerate() {
        let no = i + 1;
        if raw.trim_start().starts_with("```") {
            if !current.is_empty() {
                blocks.push(std::mem::take(&mut current));
            }
            fenced = !fenced;
            indented = false;
            previous_blank = false;
            continue;
        }
        let blank = raw.trim().is_empty();
        if fenced {
            current.push(Line {
                no,
                text: raw.to_owned(),
            });
        } else if let Some(code) = raw.strip_prefix("    ")
            && (indented || previous_blank)
        {
            indented = true;
            current.push(Line {
                no,
                text: code.to_owned(),
            });
        } else if !blank && indented {
            // Markdown ends an indented block at the first line that is not indented.
            indented = false;
            blocks.push(std::mem::take(&mut current));
        }
        previous_blank = blank;
    }
    if !current.is_empty() {
        blocks.push(current);
    }
    blocks
}

fn parse_items(readme: &str) -> Vec<Item> {
    let mut items = Vec::new();
    for block in code_blocks(readme) {
        let prompted = block.iter().any(|l| l.text.starts_with("$ "));
        let mut i = 0;
        while i < block.len() {
            let line = &block[i];
            let text = line.text.trim();
            let command_text = if prompted {
                text.strip_prefix("$ ")
            } else if text.is_empty() || text.starts_with('#') {
                None
            } else {
                Some(text)
            };
            let Some(first) = command_text else {
                i += 1;
                continue;
            };
            // Continuation lines.
            let mut command = first.to_owned();
            while command.ends_with('\\') && i + 1 < block.len() {
                command.pop();
                i += 1;
                command.push(' ');
                command.push_str(block[i].text.trim());
            }
            i += 1;
            // What the block shows as this command's answer.
            let mut answer = Vec::new();
            if let Ok(lexed) = lex(&command, &|_| Ok(String::new()))
                && let Some(comment) = lexed.comment
            {
                answer.push(Line {
                    no: block[i - 1].no,
                    text: comment,
                });
            }
            if prompted {
                while i < block.len() && !block[i].text.starts_with("$ ") {
                    answer.push(block[i].clone());
                    i += 1;
                }
            } else {
                let mut seen_status_line =
                    answer.first().is_some_and(|l| l.text.starts_with("HTTP/"));
                while i < block.len() {
                    let Some(c) = block[i].text.trim().strip_prefix('#') else {
                        break;
                    };
                    let c = c.trim();
                    let is_answer = c.starts_with("HTTP/")
                        || c.starts_with('{')
                        || c.starts_with('[')
                        || (seen_status_line && header_line(c).is_some());
                    if !is_answer {
                        break;
                    }
                    seen_status_line |= c.starts_with("HTTP/");
                    answer.push(Line {
                        no: block[i].no,
                        text: c.to_owned(),
                    });
                    i += 1;
                }
            }
            let no = line.no;
            let program = command.split_whitespace().next().unwrap_or("").to_owned();
            items.push(if program.starts_with("ID=") {
                Item::BindId { no }
            } else if program.starts_with("SWEEP=") {
                Item::BindSweep { no }
            } else if program == "curl" {
                Item::Curl {
                    no,
                    command,
                    answer,
                }
            } else if program == "websocat" {
                if prompted {
                    Item::Stream {
                        no,
                        command,
                        frames: answer,
                    }
                } else {
                    Item::Malformed {
                        no,
                        reason: "a websocat example needs a `$ ` prompt, its frames below it"
                            .to_owned(),
                    }
                }
            } else {
                Item::Skipped { no, program }
            });
        }
    }
    items
}

/// `name: value` of a header line.
fn header_line(text: &str) -> Option<(&str, &str)> {
    let (name, value) = text.split_once(": ")?;
    (!name.is_empty() && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-'))
        .then_some((name, value))
}

/// What the README shows as an answer: a status, headers and a JSON body, each optional.
#[derive(Debug, Default)]
struct Shown {
    status: Option<(usize, u16)>,
    headers: Vec<(usize, String, String)>,
    json: Option<(usize, Doc)>,
}

fn shown(answer: &[Line]) -> Result<Shown, (usize, String)> {
    let mut s = Shown::default();
    let mut in_headers = false;
    for line in answer {
        let text = line.text.trim();
        if let Some(rest) = text.strip_prefix("HTTP/") {
            let code = rest
                .split_whitespace()
                .nth(1)
                .and_then(|c| c.parse().ok())
                .ok_or((line.no, format!("unreadable status line {text:?}")))?;
            s.status = Some((line.no, code));
            in_headers = true;
        } else if in_headers && let Some((name, value)) = header_line(text) {
            s.headers
                .push((line.no, name.to_ascii_lowercase(), value.to_owned()));
        } else if text.starts_with('{') || text.starts_with('[') {
            in_headers = false;
            if s.json.is_some() {
                return Err((line.no, "a second JSON answer for one command".to_owned()));
            }
            let (doc, _) = Doc::parse(text).map_err(|e| (line.no, e))?;
            s.json = Some((line.no, doc));
        } else if let Some(code) = leading_status(text) {
            s.status = Some((line.no, code));
        } else {
            in_headers = false;
        }
    }
    Ok(s)
}

/// `204`, `503 shutting_down`: a status at the start of a comment.
fn leading_status(text: &str) -> Option<u16> {
    let digits: String = text.chars().take_while(char::is_ascii_digit).collect();
    let rest = &text[digits.len()..];
    (digits.len() == 3 && (rest.is_empty() || !rest.starts_with(|c: char| c.is_alphanumeric())))
        .then(|| digits.parse().ok())
        .flatten()
        .filter(|c| (100..600).contains(c))
}

// ---------------------------------------------------------------------------------------
// Shell words
// ---------------------------------------------------------------------------------------

#[derive(Debug, Default, PartialEq)]
struct Lexed {
    words: Vec<String>,
    /// `> file`.
    redirect: Option<String>,
    /// The words after `|`.
    pipe: Vec<String>,
    /// The text after an unquoted `#`.
    comment: Option<String>,
}

/// Splits a command line as a POSIX shell would, for the subset the README uses: quotes,
/// `$NAME` (expanded by `var`), backslash escapes, `#` comments, `>` and one `|`.
fn lex(line: &str, var: &dyn Fn(&str) -> Result<String, String>) -> Result<Lexed, String> {
    let mut out = Lexed::default();
    let mut word: Option<String> = None;
    let mut target = 0; // 0: words, 1: redirect, 2: pipe
    let chars: Vec<char> = line.chars().collect();
    let mut i = 0;
    let finish = |word: &mut Option<String>, target: usize, out: &mut Lexed| {
        if let Some(w) = word.take() {
            match target {
                0 => out.words.push(w),
                1 => out.redirect = Some(w),
                _ => out.pipe.push(w),
            }
        }
    };
    let read_var = |i: &mut usize| -> Result<String, String> {
        let start = *i;
        while *i < chars.len() && (chars[*i].is_ascii_alphanumeric() || chars[*i] == '_') {
            *i += 1;
        }
        if start == *i {
            return Err("a `$` that is not a variable".to_owned());
        }
        var(&chars[start..*i].iter().collect::<String>())
    };
    while i < chars.len() {
        let c = chars[i];
        match c {
            ' ' | '\t' => {
                finish(&mut word, target, &mut out);
                i += 1;
            }
            '#' if word.is_none() => {
                out.comment = Some(chars[i + 1..].iter().collect::<String>().trim().to_owned());
                break;
            }
            '>' | '|' => {
                finish(&mut word, target, &mut out);
                target = if c == '>' { 1 } else { 2 };
                i += 1;
            }
            '\'' => {
                let end = chars[i + 1..]
                    .iter()
                    .position(|&c| c == '\'')
                    .ok_or("an unclosed '")?;
                word.get_or_insert_default()
                    .extend(&chars[i + 1..i + 1 + end]);
                i += end + 2;
            }
            '"' => {
                let w = word.get_or_insert_default();
                i += 1;
                loop {
                    match chars.get(i) {
                        None => return Err("an unclosed \"".to_owned()),
                        Some('"') => break,
                        Some('\\') if matches!(chars.get(i + 1), Some('"' | '\\' | '$')) => {
                            w.push(chars[i + 1]);
                            i += 2;
                        }
                        Some('$') => {
                            i += 1;
                            w.push_str(&read_var(&mut i)?);
                        }
                        Some(&c) => {
                            w.push(c);
                            i += 1;
                        }
                    }
                }
                i += 1;
            }
            '\\' => {
                let next = *chars.get(i + 1).ok_or("a trailing \\")?;
                word.get_or_insert_default().push(next);
                i += 2;
            }
            '$' => {
                i += 1;
                let value = read_var(&mut i)?;
                word.get_or_insert_default().push_str(&value);
            }
            ';' | '&' | '<' | '`' | '(' | ')' => {
                return Err(format!("`{c}` is more shell than this test reads"));
            }
            _ => {
                word.get_or_insert_default().push(c);
                i += 1;
            }
        }
    }
    finish(&mut word, target, &mut out);
    Ok(out)
}

// ---------------------------------------------------------------------------------------
// Replaying
// ---------------------------------------------------------------------------------------

struct Replay<'a> {
    app: &'a TestApp,
    client: reqwest::Client,
    vars: BTreeMap<String, String>,
    /// Files the examples wrote (`> file`, `-o file`), by the name they gave.
    files: BTreeMap<String, Vec<u8>>,
    last_created: Option<String>,
    created: Vec<String>,
    last_sweep: Option<String>,
    show: bool,
}

/// A curl command line, read.
#[derive(Debug, Default)]
struct Curl {
    method: Option<String>,
    headers: Vec<(String, String)>,
    data: Option<String>,
    include_headers: bool,
    head: bool,
    output: Option<String>,
    url: Option<String>,
}

fn parse_curl(words: &[String]) -> Result<Curl, String> {
    let mut c = Curl::default();
    let mut args = words[1..].iter();
    while let Some(arg) = args.next() {
        let mut value_of = |flag: &str, attached: &str| -> Result<String, String> {
            if attached.is_empty() {
                args.next()
                    .cloned()
                    .ok_or_else(|| format!("{flag} without a value"))
            } else {
                Ok(attached.to_owned())
            }
        };
        if let Some(rest) = arg.strip_prefix("-X") {
            c.method = Some(value_of("-X", rest)?);
        } else if let Some(rest) = arg.strip_prefix("-H") {
            let h = value_of("-H", rest)?;
            let (name, value) = h
                .split_once(':')
                .ok_or_else(|| format!("header {h:?} has no `:`"))?;
            c.headers
                .push((name.trim().to_owned(), value.trim().to_owned()));
        } else if let Some(rest) = arg.strip_prefix("-d") {
            c.data = Some(value_of("-d", rest)?);
        } else if let Some(rest) = arg.strip_prefix("-o") {
            c.output = Some(value_of("-o", rest)?);
        } else if let Some(flags) = arg.strip_prefix('-') {
            for f in flags.chars() {
                match f {
                    // Silent and show-errors change only what curl prints of itself.
                    's' | 'S' => {}
                    'i' => c.include_headers = true,
                    'I' => {
                        c.head = true;
                        c.include_headers = true;
                    }
                    _ => return Err(format!("curl option -{f} is not one this test reads")),
                }
            }
        } else if c.url.replace(arg.clone()).is_some() {
            return Err("two URLs".to_owned());
        }
    }
    Ok(c)
}

/// `localhost:8080/path` (with or without a scheme) → the path, or an error.
fn readme_path(url: &str, schemes: &[&str]) -> Result<String, String> {
    let mut rest = url;
    for scheme in schemes {
        if let Some(r) = rest.strip_prefix(scheme) {
            rest = r;
            break;
        }
    }
    README_HOSTS
        .iter()
        .find_map(|host| rest.strip_prefix(host))
        .filter(|path| path.is_empty() || path.starts_with('/'))
        .map(|path| if path.is_empty() { "/" } else { path }.to_owned())
        .ok_or_else(|| format!("{url} is not on {}", README_HOSTS.join(" or ")))
}

impl Replay<'_> {
    /// `SWEEP=...`: `$SWEEP` is the last sweep created, once it has finished.
    async fn bind_sweep(&mut self) -> Result<(), String> {
        let id = self
            .last_sweep
            .clone()
            .ok_or("SWEEP= before any example created a sweep")?;
        let start = Instant::now();
        loop {
            let body: Value = self
                .client
                .get(self.app.url(&format!("/v1/sweeps/{id}")))
                .send()
                .await
                .map_err(|e| format!("GET the sweep: {e}"))?
                .json()
                .await
                .map_err(|e| format!("the sweep's body: {e}"))?;
            let state = body.pointer("/sweep/state").and_then(Value::as_str);
            if matches!(state, Some("done" | "cancelled" | "failed")) {
                break;
            }
            if start.elapsed() > WAIT {
                return Err(format!("the sweep is still {state:?} after {WAIT:?}"));
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        self.vars.insert("SWEEP".to_owned(), id);
        Ok(())
    }

    fn lex(&self, command: &str) -> Result<Lexed, String> {
        lex(command, &|name| {
            self.vars
                .get(name)
                .cloned()
                .ok_or_else(|| format!("${name} is not set at this point"))
        })
    }

    async fn curl(&mut self, command: &str, answer: &[Line]) -> Result<(), String> {
        let lexed = self.lex(command)?;
        let curl = parse_curl(&lexed.words)?;
        if !(lexed.pipe.is_empty()
            || lexed.pipe.len() == 2
                && lexed.pipe[0] == "head"
                && lexed.pipe[1].starts_with('-')
                && lexed.pipe[1][1..].bytes().all(|b| b.is_ascii_digit()))
        {
            return Err(format!(
                "pipes into {:?}: only `| head -N`, which trims the printout, is read",
                lexed.pipe
            ));
        }
        let shown = shown(answer).map_err(|(no, e)| format!("(answer at line {no}) {e}"))?;
        let path = readme_path(curl.url.as_deref().ok_or("no URL")?, &["http://"])?;
        let method = match (&curl.method, curl.head, &curl.data) {
            (Some(m), _, _) => m.clone(),
            (None, true, _) => "HEAD".to_owned(),
            (None, false, Some(_)) => "POST".to_owned(),
            (None, false, None) => "GET".to_owned(),
        };
        let method = reqwest::Method::from_bytes(method.as_bytes()).map_err(|e| e.to_string())?;
        let mut request = self.client.request(method, self.app.url(&path));
        let mut content_type = false;
        for (name, value) in &curl.headers {
            content_type |= name.eq_ignore_ascii_case("content-type");
            request = request.header(name, value);
        }
        if let Some(data) = &curl.data {
            let bytes = match data.strip_prefix('@') {
                Some(file) => self.read_file(file)?,
                None => data.clone().into_bytes(),
            };
            // As curl's -d does: line breaks of a file are dropped, and the type is a form's
            // unless the command sets one.
            let bytes: Vec<u8> = bytes
                .into_iter()
                .filter(|b| *b != b'\n' && *b != b'\r')
                .collect();
            if !content_type {
                request = request.header("content-type", "application/x-www-form-urlencoded");
            }
            request = request.body(bytes);
        }
        let response = request.send().await.map_err(|e| format!("request: {e}"))?;
        let status = response.status().as_u16();
        let headers = response.headers().clone();
        let body = response
            .bytes()
            .await
            .map_err(|e| format!("body: {e}"))?
            .to_vec();
        if self.show {
            eprintln!(
                "{command}\n  -> {status} {}",
                String::from_utf8_lossy(&body[..body.len().min(3000)])
            );
        }
        let body_json: Option<Value> = serde_json::from_slice(&body).ok();
        if status == 201
            && let Some(id) = body_json
                .as_ref()
                .and_then(|b| b.pointer("/session/id"))
                .and_then(Value::as_str)
        {
            self.last_created = Some(id.to_owned());
            self.created.push(id.to_owned());
        }
        if status == 201
            && let Some(id) = body_json
                .as_ref()
                .and_then(|b| b.pointer("/sweep/id"))
                .and_then(Value::as_str)
        {
            self.last_sweep = Some(id.to_owned());
        }
        for file in [&curl.output, &lexed.redirect].into_iter().flatten() {
            self.files.insert(file.clone(), body.clone());
        }

        let mut problems = Vec::new();
        let shown_code = shown.json.as_ref().and_then(|(_, d)| d.error_code());
        let expected = match (shown.status, shown_code) {
            (Some((_, s)), _) => Some(s),
            (None, Some(code)) => Some(
                ErrorCode::ALL
                    .iter()
                    .find(|c| c.as_str() == code)
                    .ok_or_else(|| format!("shows the error code {code:?}, which the API has not"))?
                    .status()
                    .as_u16(),
            ),
            (None, None) => None,
        };
        match expected {
            Some(s) if s != status => problems.push(format!("status {status}, shown {s}")),
            None if !(200..300).contains(&status) => problems.push(format!(
                "status {status} ({}), and no error is shown",
                String::from_utf8_lossy(&body[..body.len().min(300)])
            )),
            _ => {}
        }
        if !shown.headers.is_empty() && !curl.include_headers {
            problems.push("shows headers, which this command does not print (-i)".to_owned());
        }
        for (no, name, value) in &shown.headers {
            match headers.get(name.as_str()).and_then(|v| v.to_str().ok()) {
                None => problems.push(format!("line {no}: no header {name}")),
                Some(actual) if !text_matches(value, actual) => {
                    problems.push(format!("line {no}: {name}: {actual}, shown {value}"))
                }
                Some(_) => {}
            }
        }
        if let Some((no, doc)) = &shown.json {
            match &body_json {
                None => problems.push(format!(
                    "line {no}: shows JSON, the answer is not: {}",
                    String::from_utf8_lossy(&body[..body.len().min(300)])
                )),
                Some(actual) => {
                    let mut found = Vec::new();
                    doc.check(actual, "$", None, &mut found);
                    problems.extend(found.into_iter().map(|p| format!("line {no}: {p}")));
                }
            }
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(format!("`{command}`: {}", problems.join("; ")))
        }
    }

    fn read_file(&self, name: &str) -> Result<Vec<u8>, String> {
        if let Some(bytes) = self.files.get(name) {
            return Ok(bytes.clone());
        }
        std::fs::read(format!("{}/{name}", env!("CARGO_MANIFEST_DIR"))).map_err(|e| {
            format!("-d @{name}: neither written by an earlier example nor in the repository ({e})")
        })
    }

    async fn stream(
        &mut self,
        no: usize,
        command: &str,
        frames: &[Line],
    ) -> Result<(), (usize, String)> {
        let lexed = self.lex(command).map_err(|e| (no, e))?;
        let [_, url] = &lexed.words[..] else {
            return Err((no, "websocat takes one URL here".to_owned()));
        };
        let path = readme_path(url, &["ws://"]).map_err(|e| (no, e))?;
        let url = format!("ws://{}{path}", self.app.addr);
        let (mut ws, _) = tokio::time::timeout(WAIT, tokio_tungstenite::connect_async(url))
            .await
            .map_err(|_| (no, "no upgrade in time".to_owned()))?
            .map_err(|e| (no, format!("upgrade: {e}")))?;
        let mut received: Vec<Value> = Vec::new();
        let mut read = 0;
        for frame in frames {
            let text = frame.text.trim();
            if text.is_empty() || is_elision(text) {
                continue;
            }
            let (doc, _) = Doc::parse(text).map_err(|e| (frame.no, e))?;
            let kind = doc
                .str_member("type")
                .ok_or((frame.no, "a frame without a `type`".to_owned()))?;
            if CLIENT_FRAMES.contains(&kind) {
                serde_json::from_str::<Value>(text)
                    .map_err(|e| (frame.no, format!("a client frame must be plain JSON: {e}")))?;
                ws.send(Message::text(text))
                    .await
                    .map_err(|e| (frame.no, format!("send: {e}")))?;
                continue;
            }
            let deadline = Instant::now() + WAIT;
            loop {
                let matching = received.iter().position(|f| {
                    let mut p = Vec::new();
                    f["type"] == kind && {
                        doc.check(f, "$", None, &mut p);
                        p.is_empty()
                    }
                });
                if let Some(i) = matching {
                    received.remove(i);
                    break;
                }
                let left = deadline.saturating_duration_since(Instant::now());
                if read >= MAX_FRAMES_READ || left == Duration::ZERO {
                    // The nearest miss says most about what changed.
                    let nearest = received
                        .iter()
                        .filter(|f| f["type"] == kind)
                        .map(|f| {
                            let mut p = Vec::new();
                            doc.check(f, "$", None, &mut p);
                            p.push(format!("sent {}", truncate(&f.to_string(), 600)));
                            p
                        })
                        .min_by_key(Vec::len);
                    let why = nearest.unwrap_or_else(|| vec![format!("no `{kind}` frame sent")]);
                    return Err((
                        frame.no,
                        format!("frame not sent as shown: {}", why.join("; ")),
                    ));
                }
                match tokio::time::timeout(left, ws.next()).await {
                    Ok(Some(Ok(Message::Text(t)))) => {
                        read += 1;
                        if self.show {
                            eprintln!("  <- {}", truncate(&t, 3000));
                        }
                        let v: Value = serde_json::from_str(&t).map_err(|e| {
                            (
                                frame.no,
                                format!("the server sent a frame that is not JSON: {e}"),
                            )
                        })?;
                        received.push(v);
                    }
                    Ok(Some(Ok(Message::Close(c)))) => {
                        return Err((frame.no, format!("closed by the server ({c:?})")));
                    }
                    Ok(Some(Ok(_))) => {}
                    Ok(Some(Err(e))) => return Err((frame.no, format!("read: {e}"))),
                    Ok(None) => return Err((frame.no, "the stream ended".to_owned())),
                    Err(_) => {} // the deadline: reported above on the next turn
                }
            }
        }
        let _ = ws.close(None).await;
        Ok(())
    }
}

fn truncate(s: &str, n: usize) -> String {
    match s.char_indices().nth(n) {
        Some((i, _)) => format!("{}…", &s[..i]),
        None => s.to_owned(),
    }
}

// ---------------------------------------------------------------------------------------
// Documented JSON: JSON with `…` for what is left out
// ---------------------------------------------------------------------------------------

/// A JSON value as the README shows it. Numbers keep no value: they are never compared.
#[derive(Debug, Clone, PartialEq)]
enum Doc {
    /// A bare `…`: any value.
    Any,
    Null,
    Bool(bool),
    Number,
    Str(String),
    /// The elements shown; `true` when `…` says there are more.
    Array(Vec<Doc>, bool),
    /// The members shown; `true` when `…` says there are more.
    Object(Vec<(String, Doc)>, bool),
}

const ELISIONS: [&str; 2] = ["…", "..."];

fn is_elision(text: &str) -> bool {
    ELISIONS.contains(&text)
}

impl Doc {
    /// Parses one value from the start of `text`; returns it and the rest.
    fn parse(text: &str) -> Result<(Doc, &str), String> {
        let mut p = DocParser { s: text, at: 0 };
        let v = p.value()?;
        Ok((v, &text[p.at..]))
    }

    fn str_member(&self, key: &str) -> Option<&str> {
        match self {
            Doc::Object(members, _) => members.iter().find_map(|(k, v)| match v {
                Doc::Str(s) if k == key => Some(s.as_str()),
                _ => None,
            }),
            _ => None,
        }
    }

    /// The `code` of an error envelope.
    fn error_code(&self) -> Option<&str> {
        match self {
            Doc::Object(members, _) => members
                .iter()
                .find_map(|(k, v)| (k == "error").then(|| v.str_member("code")).flatten()),
            _ => None,
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            Doc::Any => "anything",
            Doc::Null => "null",
            Doc::Bool(_) => "a boolean",
            Doc::Number => "a number",
            Doc::Str(_) => "a string",
            Doc::Array(..) => "an array",
            Doc::Object(..) => "an object",
        }
    }

    /// Pushes onto `problems` every way `actual` differs from this shape.
    fn check(&self, actual: &Value, path: &str, key: Option<&str>, problems: &mut Vec<String>) {
        let constant = key.is_some_and(|k| CONSTANT_KEYS.contains(&k));
        match (self, actual) {
            (Doc::Any, _) | (Doc::Null, Value::Null) | (Doc::Number, Value::Number(_)) => {}
            (Doc::Bool(d), Value::Bool(a)) => {
                if constant && d != a {
                    problems.push(format!("{path} is {a}, shown {d}"));
                }
            }
            (Doc::Str(d), Value::String(a)) => {
                if constant && !text_matches(d, a) {
                    problems.push(format!("{path} is {a:?}, shown {d:?}"));
                }
            }
            (Doc::Array(items, _), Value::Array(a)) => {
                if let (Some(d), Some(v)) = (items.first(), a.first()) {
                    d.check(v, &format!("{path}[0]"), key, problems);
                }
            }
            (Doc::Object(members, open), Value::Object(a)) => {
                for (k, d) in members {
                    match a.get(k) {
                        Some(v) => d.check(v, &format!("{path}.{k}"), Some(k), problems),
                        None => problems.push(format!("{path}.{k} is shown but not sent")),
                    }
                }
                if !open {
                    let extra: Vec<&String> = a
                        .keys()
                        .filter(|k| !members.iter().any(|(m, _)| m == *k))
                        .collect();
                    if !extra.is_empty() {
                        problems.push(format!("{path} has {extra:?}, not shown (and no `…`)"));
                    }
                }
            }
            (d, a) => problems.push(format!(
                "{path} is {}, shown {}",
                match a {
                    Value::Null => "null",
                    Value::Bool(_) => "a boolean",
                    Value::Number(_) => "a number",
                    Value::String(_) => "a string",
                    Value::Array(_) => "an array",
                    Value::Object(_) => "an object",
                },
                d.kind()
            )),
        }
    }
}

/// Equal once UUIDs are masked; a shown text with `…` only has to start the same.
fn text_matches(shown: &str, actual: &str) -> bool {
    let (shown, actual) = (mask_uuids(shown), mask_uuids(actual));
    match ELISIONS.iter().filter_map(|e| shown.find(e)).min() {
        Some(cut) => actual.starts_with(&shown[..cut]),
        None => shown == actual,
    }
}

/// Replaces every `xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx` (hex) by `<uuid>`.
fn mask_uuids(s: &str) -> String {
    const GROUPS: [usize; 5] = [8, 4, 4, 4, 12];
    let b = s.as_bytes();
    let uuid_at = |i: usize| -> bool {
        let mut j = i;
        for (g, len) in GROUPS.iter().enumerate() {
            if g > 0 {
                if b.get(j) != Some(&b'-') {
                    return false;
                }
                j += 1;
            }
            for _ in 0..*len {
                if !b.get(j).is_some_and(u8::is_ascii_hexdigit) {
                    return false;
                }
                j += 1;
            }
        }
        true
    };
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    while i < b.len() {
        if uuid_at(i) {
            out.push_str("<uuid>");
            i += 36;
        } else {
            let c = s[i..].chars().next().unwrap();
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

struct DocParser<'a> {
    s: &'a str,
    at: usize,
}

impl DocParser<'_> {
    fn rest(&self) -> &str {
        &self.s[self.at..]
    }

    fn ws(&mut self) {
        self.at = self.s.len() - self.rest().trim_start().len();
    }

    fn err<T>(&self, what: &str) -> Result<T, String> {
        Err(format!(
            "documented JSON, column {}: {what}",
            self.s[..self.at].chars().count() + 1
        ))
    }

    fn eat(&mut self, token: &str) -> bool {
        self.ws();
        if self.rest().starts_with(token) {
            self.at += token.len();
            true
        } else {
            false
        }
    }

    fn elision(&mut self) -> bool {
        ELISIONS.iter().any(|e| self.eat(e))
    }

    fn value(&mut self) -> Result<Doc, String> {
        self.ws();
        if self.elision() {
            return Ok(Doc::Any);
        }
        if self.eat("{") {
            let mut members = Vec::new();
            let mut open = false;
            if self.eat("}") {
                return Ok(Doc::Object(members, open));
            }
            loop {
                if self.elision() {
                    open = true;
                } else {
                    self.ws();
                    if !self.rest().starts_with('"') {
                        return self.err("expected a key or `…`");
                    }
                    let key = self.string()?;
                    if !self.eat(":") {
                        return self.err("expected `:`");
                    }
                    members.push((key, self.value()?));
                }
                if self.eat("}") {
                    return Ok(Doc::Object(members, open));
                }
                if !self.eat(",") {
                    return self.err("expected `,` or `}`");
                }
            }
        }
        if self.eat("[") {
            let mut items = Vec::new();
            let mut open = false;
            if self.eat("]") {
                return Ok(Doc::Array(items, open));
            }
            loop {
                if self.elision() {
                    open = true;
                } else {
                    items.push(self.value()?);
                }
                if self.eat("]") {
                    return Ok(Doc::Array(items, open));
                }
                if !self.eat(",") {
                    return self.err("expected `,` or `]`");
                }
            }
        }
        if self.rest().starts_with('"') {
            return Ok(Doc::Str(self.string()?));
        }
        for (word, doc) in [
            ("true", Doc::Bool(true)),
            ("false", Doc::Bool(false)),
            ("null", Doc::Null),
        ] {
            if self.eat(word) {
                return Ok(doc);
            }
        }
        let len = self
            .rest()
            .find(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c)))
            .unwrap_or(self.rest().len());
        if len > 0 && self.rest()[..len].parse::<f64>().is_ok() {
            self.at += len;
            return Ok(Doc::Number);
        }
        self.err("expected a value")
    }

    /// A JSON string at the cursor, unescaped.
    fn string(&mut self) -> Result<String, String> {
        // serde_json reads the string and reports where it ends.
        let mut de = serde_json::Deserializer::from_str(self.rest()).into_iter::<String>();
        match de.next() {
            Some(Ok(s)) => {
                self.at += de.byte_offset();
                Ok(s)
            }
            _ => self.err("a malformed string"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn problems(doc: &str, actual: Value) -> Vec<String> {
        let (d, _) = Doc::parse(doc).unwrap();
        let mut p = Vec::new();
        d.check(&actual, "$", None, &mut p);
        p
    }

    #[test]
    fn shapes_compare_keys_types_and_constants_but_not_numbers() {
        assert!(
            problems(
                r#"{"a":1,"b":[{"c":"x"}]}"#,
                json!({"a": 2.5, "b": [{"c": "y"}, 3]})
            )
            .is_empty()
        );
        assert_eq!(problems(r#"{"a":1}"#, json!({"a": 1, "b": 2})).len(), 1);
        assert_eq!(problems(r#"{"a":1,…}"#, json!({"a": "1", "b": 2})).len(), 1);
        assert_eq!(
            problems(r#"{"state":"running",…}"#, json!({"state": "paused"})).len(),
            1
        );
        assert!(
            problems(
                r#"{"x":[…],"y":{…},"id":"6f1c…"}"#,
                json!({"x": [1], "y": {"z": 1}, "id": "ab"})
            )
            .is_empty()
        );
        assert_eq!(
            problems(r#"{"error":null}"#, json!({"error": [0.1]})).len(),
            1
        );
    }

    #[test]
    fn the_old_stream_example_is_rejected() {
        // The README's reconfiguration frame before it was replaced by a real one.
        let old = r#"{"type":"event","t":4.6,"step":460,"reconfiguration":{"cause":"comm_loss","vehicle":1,"parent":{"2":0,"3":2,"4":2,"5":4},...},"injected":true}"#;
        let sent = json!({"type": "event", "t": 4.02, "step": 402,
            "reconfiguration": {"t": 4.02, "cause": "comm_loss", "vehicle": 1,
                                "parent": {"2": 0, "3": 2, "4": 5, "5": 3}, "tree_cost": 19.0},
            "injected": false});
        assert_eq!(problems(old, sent), ["$.injected is false, shown true"]);
    }

    #[test]
    fn uuids_are_masked_and_elided_texts_are_prefixes() {
        assert!(text_matches(
            "/v1/sessions/6f1c9e0a-3b1d-4d53-9a59-5d1f1b7c2e11",
            "/v1/sessions/0b5e1a0c-1111-4d53-9a59-5d1f1b7c2e99"
        ));
        assert!(text_matches("\"…", "\"610e-43\""));
        assert!(!text_matches("/v1/sessions/x", "/v1/sessions/y"));
    }

    #[test]
    fn shell_words_quotes_variables_comments_and_redirects() {
        let var = |n: &str| match n {
            "ID" => Ok("abc".to_owned()),
            _ => Err(format!("${n} unset")),
        };
        let l = lex(
            r##"curl -s "localhost:8080/v1/sessions/$ID/telemetry?format=csv" -d '{"a": "# x"}' > t.csv   # {"k":1}"##,
            &var,
        )
        .unwrap();
        assert_eq!(
            l.words,
            [
                "curl",
                "-s",
                "localhost:8080/v1/sessions/abc/telemetry?format=csv",
                "-d",
                r##"{"a": "# x"}"##
            ]
        );
        assert_eq!(l.redirect.as_deref(), Some("t.csv"));
        assert_eq!(l.comment.as_deref(), Some(r#"{"k":1}"#));
        assert!(lex("curl $TOKEN", &var).is_err());
        assert_eq!(
            lex("curl -s x | head -3", &var).unwrap().pipe,
            ["head", "-3"]
        );
    }

    #[test]
    fn answers_read_status_headers_and_json() {
        let lines = |texts: &[&str]| -> Vec<Line> {
            texts
                .iter()
                .enumerate()
                .map(|(no, t)| Line {
                    no,
                    text: (*t).to_owned(),
                })
                .collect()
        };
        let s = shown(&lines(&[
            "HTTP/1.1 201 Created",
            "location: /v1/x",
            r#"{"a":1}"#,
        ]))
        .unwrap();
        assert_eq!(s.status, Some((0, 201)));
        assert_eq!(s.headers, [(1, "location".to_owned(), "/v1/x".to_owned())]);
        assert!(s.json.is_some());
        let s = shown(&lines(&[
            r#"{"status":"ready"}, 503 shutting_down while stopping"#,
        ]))
        .unwrap();
        assert_eq!(s.status, None);
        assert_eq!(shown(&lines(&["204"])).unwrap().status, Some((0, 204)));
    }
}
