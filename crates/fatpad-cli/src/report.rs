//! The error line: what `fatpad` prints on stderr when it fails.
//!
//! Exactly one line, `fatpad: error: MESSAGE`, exit code 2. The message is the
//! error and its causes joined by `: `, a cause left out when the text before it
//! already says it (library errors often print their source inside their own
//! message); control characters (ESC, BEL, newlines…) are escaped as `\u{1b}`;
//! any run of more than [`MAX_ECHO`] characters without a space (a file name, a
//! handle name from a file) is cut with `…`, and the whole line to [`MAX_LINE`].

use std::process::ExitCode;

/// The longest run of non-space characters kept from a message (echoed input).
pub const MAX_ECHO: usize = 200;
/// The longest message kept.
pub const MAX_LINE: usize = 1000;

/// Prints the error line and returns exit code 2.
pub fn fail(message: &str) -> ExitCode {
    use std::io::Write;
    let line = format!("fatpad: error: {}\n", sanitize(message));
    // Nothing better to do if stderr itself cannot be written.
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
    ExitCode::from(2)
}

/// The error and its causes on one line, each cause once.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut message = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        let text = text.trim();
        if text.is_empty() || message.contains(text) {
            continue;
        }
        if !message.is_empty() {
            message.push_str(": ");
        }
        message.push_str(text);
    }
    message
}

/// A clap usage error as one line: its first line, with the items clap lists
/// below it (the missing arguments' names) joined on.
pub fn usage_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let mut lines = text.lines().map(str::trim).take_while(|l| !l.starts_with("Usage:"));
    let first = lines.next().unwrap_or("bad arguments").trim_start_matches("error: ").to_string();
    let items: Vec<&str> =
        lines.filter(|l| !l.is_empty() && !l.starts_with("For more information")).collect();
    let tip: Vec<&str> = items.iter().copied().filter(|l| l.starts_with("tip:")).collect();
    let named: Vec<&str> = items.iter().copied().filter(|l| !l.starts_with("tip:")).collect();
    let mut line = first;
    if !named.is_empty() {
        if !line.ends_with(':') {
            line.push(':');
        }
        line.push(' ');
        line.push_str(&named.join(", "));
    }
    for t in tip {
        line.push_str(&format!(" ({t})"));
    }
    line
}

/// Escapes control characters and cuts long runs (see the module documentation).
pub fn sanitize(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(MAX_LINE + 8));
    let (mut run, mut kept) = (0, 0);
    let mut cut = false;
    for c in message.chars() {
        if kept >= MAX_LINE {
            out.push('…');
            return out;
        }
        if c == ' ' {
            run = 0;
            cut = false;
        } else if cut {
            continue;
        } else {
            run += 1;
        }
        kept += 1;
        if run > MAX_ECHO {
            out.push('…');
            cut = true;
        } else if c.is_control() {
            out.push_str(&c.escape_unicode().to_string());
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_cuts() {
        assert_eq!(sanitize("a\u{1b}[31mb\u{7}\nc"), "a\\u{1b}[31mb\\u{7}\\u{a}c");
        let long = "x".repeat(10_000);
        let s = sanitize(&format!("handle `{long}` unknown"));
        assert!(s.chars().count() < 230, "{}", s.len());
        assert!(s.ends_with("… unknown"), "{s}");
        let words = "word ".repeat(1000);
        assert!(sanitize(&words).chars().count() <= MAX_LINE + 1);
    }

    #[test]
    fn causes_once() {
        let inner = anyhow::anyhow!("key must be a string at line 1 column 2");
        let e = inner
            .context("invalid glTF JSON: key must be a string at line 1 column 2")
            .context("cannot read a.gltf");
        assert_eq!(
            one_line(&e),
            "cannot read a.gltf: invalid glTF JSON: key must be a string at line 1 column 2"
        );
    }
}
