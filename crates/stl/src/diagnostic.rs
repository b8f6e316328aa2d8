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
    let line_no = source[..start].matches('\n').count() + 1;
    let line = source[line_start..line_end].trim_end_matches('\r');
    let column = source[line_start..start].chars().count();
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

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}
