//! Turns formula text into tokens.

use crate::parser::error::{ParseError, ParseErrorKind};
use crate::span::Span;

/// A token kind. Keywords are case-sensitive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Tok {
    Ident,
    Number,
    /// A number with a time unit directly after it: `1.5s`, `500ms`.
    Duration,
    Colon,
    LParen,
    RParen,
    LBracket,
    RBracket,
    Comma,
    Plus,
    Minus,
    Star,
    Slash,
    Lt,
    Le,
    Gt,
    Ge,
    Arrow,
    Not,
    And,
    Or,
    Always,
    Eventually,
    Once,
    Historically,
    Prev,
    Next,
    Rise,
    Fall,
    Until,
    Since,
    Unless,
    Iff,
    Xor,
    StrongNext,
    StrongPrev,
    Sqrt,
    Exp,
    Pow,
    True,
    False,
    Abs,
    Eof,
}

impl Tok {
    /// How the token is named in an "expected ..." message.
    pub(crate) fn describe(self) -> &'static str {
        match self {
            Tok::Ident => "a name",
            Tok::Number => "a number",
            Tok::Duration => "a time",
            Tok::Colon => "':'",
            Tok::LParen => "'('",
            Tok::RParen => "')'",
            Tok::LBracket => "'['",
            Tok::RBracket => "']'",
            Tok::Comma => "','",
            Tok::Plus => "'+'",
            Tok::Minus => "'-'",
            Tok::Star => "'*'",
            Tok::Slash => "'/'",
            Tok::Lt => "'<'",
            Tok::Le => "'<='",
            Tok::Gt => "'>'",
            Tok::Ge => "'>='",
            Tok::Arrow => "'->'",
            Tok::Not => "'!'",
            Tok::And => "'&'",
            Tok::Or => "'|'",
            Tok::Always => "'G'",
            Tok::Eventually => "'F'",
            Tok::Once => "'once'",
            Tok::Historically => "'historically'",
            Tok::Prev => "'prev'",
            Tok::Next => "'next'",
            Tok::Rise => "'rise'",
            Tok::Fall => "'fall'",
            Tok::Until => "'U'",
            Tok::Since => "'S'",
            Tok::Unless => "'W'",
            Tok::Iff => "'<->'",
            Tok::Xor => "'xor'",
            Tok::StrongNext => "'s_next'",
            Tok::StrongPrev => "'s_prev'",
            Tok::Sqrt => "'sqrt'",
            Tok::Exp => "'exp'",
            Tok::Pow => "'pow'",
            Tok::True => "'true'",
            Tok::False => "'false'",
            Tok::Abs => "'abs'",
            Tok::Eof => "end of input",
        }
    }
}

/// One token and where it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Token {
    pub(crate) kind: Tok,
    pub(crate) span: Span,
}

fn keyword(word: &str) -> Option<Tok> {
    Some(match word {
        "G" | "always" => Tok::Always,
        "F" | "eventually" => Tok::Eventually,
        "O" | "once" => Tok::Once,
        "H" | "historically" => Tok::Historically,
        "Y" | "prev" => Tok::Prev,
        "X" | "next" => Tok::Next,
        "s_prev" => Tok::StrongPrev,
        "s_next" => Tok::StrongNext,
        "rise" => Tok::Rise,
        "fall" => Tok::Fall,
        "U" | "until" => Tok::Until,
        "S" | "since" => Tok::Since,
        "W" | "unless" => Tok::Unless,
        "iff" => Tok::Iff,
        "xor" => Tok::Xor,
        "sqrt" => Tok::Sqrt,
        "exp" => Tok::Exp,
        "pow" => Tok::Pow,
        "not" => Tok::Not,
        "and" => Tok::And,
        "or" => Tok::Or,
        "implies" => Tok::Arrow,
        "true" => Tok::True,
        "false" => Tok::False,
        "abs" => Tok::Abs,
        _ => return None,
    })
}

/// Whether `name` lexes as one signal name: an ASCII letter or `_`, then letters, digits and
/// `_`, and no keyword (`G`, `and`, `true`, ...).
pub(crate) fn is_signal_name(name: &str) -> bool {
    let mut bytes = name.bytes();
    bytes.next().is_some_and(|b| b.is_ascii_alphabetic() || b == b'_')
        && bytes.all(|b| b.is_ascii_alphanumeric() || b == b'_')
        && keyword(name).is_none()
}

/// Splits `src` into tokens, ending with one `Eof` token.
pub(crate) fn tokenize(src: &str) -> Result<Vec<Token>, ParseError> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let start = i;
        let c = bytes[i];
        let single = |kind| Token { kind, span: Span::new(start, start + 1) };
        let double = |kind| Token { kind, span: Span::new(start, start + 2) };
        let next = bytes.get(i + 1).copied();
        let token = match c {
            b' ' | b'\t' | b'\n' | b'\r' => {
                i += 1;
                continue;
            }
            b'(' => single(Tok::LParen),
            b')' => single(Tok::RParen),
            b'[' => single(Tok::LBracket),
            b']' => single(Tok::RBracket),
            b',' => single(Tok::Comma),
            b':' => single(Tok::Colon),
            b'+' => single(Tok::Plus),
            b'*' => single(Tok::Star),
            b'/' => single(Tok::Slash),
            b'-' if next == Some(b'>') => double(Tok::Arrow),
            b'-' => single(Tok::Minus),
            b'<' if next == Some(b'-') && bytes.get(i + 2) == Some(&b'>') => {
                Token { kind: Tok::Iff, span: Span::new(start, start + 3) }
            }
            b'<' if next == Some(b'=') => double(Tok::Le),
            b'<' => single(Tok::Lt),
            b'>' if next == Some(b'=') => double(Tok::Ge),
            b'>' => single(Tok::Gt),
            b'!' if next == Some(b'=') => {
                return Err(ParseError::new(
                    ParseErrorKind::Unsupported("'!='; STL compares with <=, >=, < or >"),
                    Span::new(start, start + 2),
                ));
            }
            b'!' => single(Tok::Not),
            b'&' if next == Some(b'&') => double(Tok::And),
            b'&' => single(Tok::And),
            b'|' if next == Some(b'|') => double(Tok::Or),
            b'|' => single(Tok::Or),
            b'=' => {
                let (len, what) = match next {
                    Some(b'=') => (2, "'=='; STL compares with <=, >=, < or >"),
                    Some(b'>') => (2, "'=>'; implication is written '->'"),
                    _ => (1, "'='; STL compares with <=, >=, < or >"),
                };
                return Err(ParseError::new(
                    ParseErrorKind::Unsupported(what),
                    Span::new(start, start + len),
                ));
            }
            b'0'..=b'9' | b'.' => {
                let (end, duration) = scan_number(bytes, i)?;
                i = end;
                let kind = if duration { Tok::Duration } else { Tok::Number };
                out.push(Token { kind, span: Span::new(start, i) });
                continue;
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                    i += 1;
                }
                let kind = keyword(&src[start..i]).unwrap_or(Tok::Ident);
                out.push(Token { kind, span: Span::new(start, i) });
                continue;
            }
            _ => {
                // Report the whole character, so the span stays on char boundaries.
                let ch = src[start..].chars().next().unwrap_or('\u{fffd}');
                return Err(ParseError::new(
                    ParseErrorKind::UnexpectedChar(ch),
                    Span::new(start, start + ch.len_utf8()),
                ));
            }
        };
        i = token.span.end;
        out.push(token);
    }
    out.push(Token { kind: Tok::Eof, span: Span::new(bytes.len(), bytes.len()) });
    Ok(out)
}

/// The time units a bound may carry, and their length in seconds.
pub(crate) const UNITS: [(&str, f64); 4] = [("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9)];

/// Scans `digits [. digits] [(e|E) [+|-] digits]` (or `.digits ...`) from `i`, and a time unit
/// directly after it; returns its end and whether it has a unit.
fn scan_number(bytes: &[u8], mut i: usize) -> Result<(usize, bool), ParseError> {
    let start = i;
    let digits = |i: &mut usize| {
        let from = *i;
        while *i < bytes.len() && bytes[*i].is_ascii_digit() {
            *i += 1;
        }
        *i - from
    };
    let mut count = digits(&mut i);
    if i < bytes.len() && bytes[i] == b'.' {
        i += 1;
        count += digits(&mut i);
    }
    if count == 0 {
        return Err(ParseError::new(ParseErrorKind::BadNumber, Span::new(start, i)));
    }
    if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
        let mut j = i + 1;
        if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
            j += 1;
        }
        if digits(&mut j) == 0 {
            return Err(ParseError::new(ParseErrorKind::BadNumber, Span::new(start, j)));
        }
        i = j;
    }
    let name = |b: &u8| b.is_ascii_alphanumeric() || *b == b'_';
    let word_end = i + bytes[i..].iter().take_while(|b| name(b)).count();
    if word_end > i {
        // `1.5s`, `500ms`: a time (for interval bounds).
        if UNITS.iter().any(|(u, _)| u.as_bytes() == &bytes[i..word_end]) {
            return Ok((word_end, true));
        }
        // `2x` is almost certainly a missing `*`: say so rather than "expected ...".
        return Err(ParseError::new(ParseErrorKind::NumberFollowedByName, Span::new(start, i + 1)));
    }
    Ok((i, false))
}
