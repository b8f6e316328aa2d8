//! Rendering an error message with the offending source line and a caret under the span.

use std::fmt::Write;

use crate::span::Span;

/// Formats `message` with the line of `source` that holds `span` and carets under the span:
///
/// ```text
/// error: expected ']' after interval bound, found 'x'
///  --> 1:8
///   |
/// 1 | G[0,10 x >= 0
///   |        ^
/// ```
///
/// Columns count characters, not bytes. A span past the end of `source` is clamped to it.
pub fn render(source: &str, span: Span, message: &str) -> String {
    let start = floor_char_boundary(source, span.start.min(source.len()));
    let end = floor_char_boundary(source, span.end.clamp(start, source.len()));
    let line_start = source[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = source[start..].find('\n').map_or(source.len(), |i| start + i);
    let (line_no, column) = line_column(source, start);
    let column = column - 1;
    let line = source[line_start..line_end].trim_end_matches('\r');
    let width = source[start..end.min(line_end)].chars().count().max(1);
    let gutter = line_no.to_string().len();

    let mut out = String::new();
    let pad = " ".repeat(gutter);
    let _ = writeln!(out, "error: {message}");
    let _ = writeln!(out, "{pad}--> {line_no}:{}", column + 1);
    let _ = writeln!(out, "{pad} |");
    let _ = writeln!(out, "{line_no} | {line}");
    let _ = write!(out, "{pad} | {}{}", " ".repeat(column), "^".repeat(width));
    out
}

/// The 1-based line and column (in characters) of byte `offset` of `source`: the one place that
/// turns a byte offset into a position a person reads, for formulas, scenario files and Python.
/// An offset past the end, or inside a character, counts as the character it falls in.
pub fn line_column(source: &str, offset: usize) -> (usize, usize) {
    let at = floor_char_boundary(source, offset.min(source.len()));
    let before = &source[..at];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}
