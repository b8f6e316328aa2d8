//! Formula text to [`Formula`]: a Pratt parser over the grammar of the crate docs.
//!
//! Formulas and arithmetic share one precedence table, loosest first:
//!
//! | level | operators | associativity |
//! |---|---|---|
//! | 1 | `->` `implies` | right |
//! | 2 | `\|` `or` | left (flattened) |
//! | 3 | `&` `and` | left (flattened) |
//! | 4 | `U[a,b]` `until[a,b]` | right |
//! | - | prefix `!` `not` `G[a,b]` `F[a,b]`: their operand extends over one comparison | |
//! | 5 | `<=` `>=` `<` `>` | none |
//! | 6 | `+` `-` | left |
//! | 7 | `*` `/` | left |
//! | - | prefix `-` | |
//!
//! so `G[0,5] x >= 0 & y` is `(G[0,5] (x >= 0)) & y`. Nesting is limited to [`MAX_DEPTH`]
//! levels of operators and [`MAX_PARENS`] levels of parentheses, and the parser grows its stack when it runs low (`stacker`), so no input can
//! exhaust the stack of the calling thread.

mod error;
mod lexer;

pub use error::{ParseError, ParseErrorKind};

/// Whether a formula can refer to a signal called `name`: an ASCII letter or `_` followed by
/// letters, digits and `_`, and not a keyword (`G`, `F`, `U`, `and`, `not`, `true`, ...).
/// A host that names signals after its own objects (regions, variables) refuses the others,
/// since no formula could mention them.
pub fn is_signal_name(name: &str) -> bool {
    lexer::is_signal_name(name)
}

use crate::ast::{Atom, Cmp, Expr, Formula, FormulaKind, Interval, Predicate, Term, unsigned_zero};
use crate::span::Span;
use lexer::{Tok, Token};

/// The deepest nesting of operators the parser accepts (operands of `!`, `G`, `F`, `abs`, and
/// chains of `->` or `U`); deeper input is a [`ParseErrorKind::TooDeep`] error, never a stack
/// overflow.
pub const MAX_DEPTH: usize = 128;

/// The deepest nesting of parentheses the parser accepts. It is twice [`MAX_DEPTH`], so the
/// printed form of any formula the parser accepts (which adds at most one level of
/// parentheses per operator) parses again.
pub const MAX_PARENS: usize = 2 * MAX_DEPTH;

/// Parses formula text.
///
/// ```
/// let f = stl::parse("G[0,210] F[0,90] (charger1 | charger2)").unwrap();
/// assert_eq!(f.horizon(), 300);
/// assert_eq!(f.to_string(), "G[0,210] F[0,90] (charger1 | charger2)");
///
/// let err = stl::parse("G[9,3] x >= 0").unwrap_err();
/// assert_eq!(err.to_string(), "interval [9,3]: upper bound below lower bound");
/// ```
pub fn parse(src: &str) -> Result<Formula, ParseError> {
    parse_with(src, &ParseOptions::default())
}

/// A time unit of interval bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeUnit {
    /// Seconds.
    S,
    /// Milliseconds.
    Ms,
    /// Microseconds.
    Us,
    /// Nanoseconds.
    Ns,
}

impl TimeUnit {
    /// Its length in seconds.
    pub fn seconds(self) -> f64 {
        match self {
            TimeUnit::S => 1.0,
            TimeUnit::Ms => 1e-3,
            TimeUnit::Us => 1e-6,
            TimeUnit::Ns => 1e-9,
        }
    }

    /// The unit written `text` (`s`, `ms`, `us`, `ns`).
    pub fn from_name(text: &str) -> Option<TimeUnit> {
        Some(match text {
            "s" => TimeUnit::S,
            "ms" => TimeUnit::Ms,
            "us" => TimeUnit::Us,
            "ns" => TimeUnit::Ns,
            _ => return None,
        })
    }
}

/// How [`parse_with`] reads a formula. The default is [`parse`]'s: bounds in steps, this
/// crate's semantics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParseOptions {
    /// Seconds between samples. With it, interval bounds may be times (`F[0.5s, 1.5s]`,
    /// `[500ms:1500ms]`), turned into whole steps (a bound between two steps is an error).
    pub sampling_period: Option<f64>,
    /// The unit of bounds written without one (RTAMT's `spec.unit`); `None`: steps. Needs
    /// `sampling_period`.
    pub unit: Option<TimeUnit>,
    /// RTAMT's meaning where it differs: `until` and `since` (and `unless`, built on until)
    /// do not ask their left operand at the witness, which is expanded through
    /// `p until[a,b] q = p U[a-1,b-1] s_next q` (for `a >= 1`; `q | p U[0,b-1] s_next q` for
    /// `a = 0`) and the same for since with `s_prev`; `iff` and `xor`, whose RTAMT robustness
    /// (`-|a - b|`) is not a robustness of the connective, are refused.
    pub rtamt: bool,
}

/// The most formula nodes the RTAMT dialect's expansions may build.
pub const MAX_NODES: usize = 1 << 20;

/// Parses formula text with `options` (time bounds, RTAMT's semantics).
///
/// ```
/// use stl::parser::{ParseOptions, TimeUnit, parse_with};
/// let ms = ParseOptions { sampling_period: Some(0.5), unit: Some(TimeUnit::Ms), ..Default::default() };
/// let f = parse_with("(req >= 3) -> F[500:1500] (gnt >= 3)", &ms).unwrap();
/// assert_eq!(f.to_string(), "req >= 3 -> F[1,3] (gnt >= 3)");
/// let s = ParseOptions { sampling_period: Some(0.5), ..Default::default() };
/// assert_eq!(parse_with("G[1s, 2s] x >= 0", &s).unwrap().to_string(), "G[2,4] (x >= 0)");
/// let err = parse_with("G[0, 0.7s] x >= 0", &s).unwrap_err();
/// assert_eq!(err.to_string(), "interval bound 0.7s is not a whole number of sampling periods (0.5 s)");
/// ```
pub fn parse_with(src: &str, options: &ParseOptions) -> Result<Formula, ParseError> {
    if let Some(p) = options.sampling_period {
        if !(p.is_finite() && p > 0.0) {
            let text = format!("{p}");
            return Err(ParseError::new(ParseErrorKind::BadSamplingPeriod(text), Span::new(0, 0)));
        }
    }
    let tokens = lexer::tokenize(src)?;
    if tokens.len() == 1 {
        return Err(ParseError::new(ParseErrorKind::Empty, Span::new(0, src.len())));
    }
    let mut parser =
        Parser { src, tokens, pos: 0, depth: 0, parens: 0, options: options.clone(), nodes: 0 };
    let item = parser.parse_bp(0)?;
    let formula = parser.formula(item)?;
    let next = parser.peek();
    if next.kind == Tok::RParen {
        return Err(ParseError::new(ParseErrorKind::UnmatchedParen, next.span));
    }
    if next.kind != Tok::Eof {
        return Err(parser.unexpected(
            vec!["'&'", "'|'", "'->'", "'<->'", "'U'", "'S'", "'W'", "end of input"],
            "after a complete formula",
        ));
    }
    Ok(formula)
}

/// Parses formula text given as bytes, rejecting invalid UTF-8 with its byte offset.
pub fn parse_bytes(bytes: &[u8]) -> Result<Formula, ParseError> {
    match std::str::from_utf8(bytes) {
        Ok(src) => parse(src),
        Err(e) => {
            let at = e.valid_up_to();
            let len = e.error_len().unwrap_or(bytes.len() - at);
            Err(ParseError::new(ParseErrorKind::InvalidUtf8, Span::new(at, at + len)))
        }
    }
}

/// Binding power of the operand of prefix `!`, `G`, `F`: one comparison.
const CMP_BP: u8 = 5;
/// Binding power of the operand of prefix `-`.
const NEG_BP: u8 = 8;
/// Contexts at or above this binding power want arithmetic, below it a formula.
const ARITH_BP: u8 = 6;

/// What a sub-parse produced: the grammar shares one table for formulas and arithmetic, and
/// the operator that consumes an item decides which it must be.
enum Item {
    Formula(Formula),
    Expr(Expr, Span),
}

impl Item {
    fn span(&self) -> Span {
        match self {
            Item::Formula(f) => f.span,
            Item::Expr(_, s) => *s,
        }
    }
}

struct Parser<'s> {
    src: &'s str,
    tokens: Vec<Token>,
    pos: usize,
    depth: usize,
    parens: usize,
    options: ParseOptions,
    /// Nodes copied by the RTAMT dialect's expansions (see [`MAX_NODES`]).
    nodes: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Token {
        self.tokens[self.pos.min(self.tokens.len() - 1)]
    }

    fn bump(&mut self) -> Token {
        let t = self.peek();
        if t.kind != Tok::Eof {
            self.pos += 1;
        }
        t
    }

    fn text(&self, span: Span) -> &str {
        &self.src[span.range()]
    }

    /// An "expected ..., found <next token>" error at the next token.
    fn unexpected(&self, expected: Vec<&'static str>, context: &'static str) -> ParseError {
        let t = self.peek();
        let found = if t.kind == Tok::Eof {
            "end of input".to_owned()
        } else {
            format!("'{}'", self.text(t.span))
        };
        ParseError::expecting(expected, found, context, t.span)
    }

    fn expect(&mut self, kind: Tok, context: &'static str) -> Result<Token, ParseError> {
        if self.peek().kind == kind {
            Ok(self.bump())
        } else {
            Err(self.unexpected(vec![kind.describe()], context))
        }
    }

    fn formula(&self, item: Item) -> Result<Formula, ParseError> {
        match item {
            Item::Formula(f) => Ok(f),
            Item::Expr(e, span) => match e.as_bare_signal() {
                Some((name, _)) => Ok(Formula::new(FormulaKind::Region(name.to_owned()), span)),
                None => Err(ParseError::new(ParseErrorKind::ExpectedFormula, span)),
            },
        }
    }

    fn expr(&self, item: Item) -> Result<(Expr, Span), ParseError> {
        match item {
            Item::Expr(e, span) => Ok((e, span)),
            Item::Formula(f) => Err(ParseError::new(ParseErrorKind::ExpectedExpression, f.span)),
        }
    }

    fn parse_bp(&mut self, min_bp: u8) -> Result<Item, ParseError> {
        // Debug builds spend ~10 KiB of stack per level: grow the stack on demand so that the
        // depth limits, not the caller's thread, decide how deep a formula may be.
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.parse_bp_inner(min_bp))
    }

    /// Parses a nested operand: one level deeper in the formula tree.
    fn nested(&mut self, min_bp: u8) -> Result<Item, ParseError> {
        self.enter(true)?;
        let item = self.parse_bp(min_bp);
        self.depth -= 1;
        item
    }

    /// Counts one more level of nesting (`tree`) or of parentheses, within the limits.
    fn enter(&mut self, tree: bool) -> Result<(), ParseError> {
        let (level, limit) =
            if tree { (self.depth + 1, MAX_DEPTH) } else { (self.parens + 1, MAX_PARENS) };
        if level > limit {
            return Err(ParseError::new(ParseErrorKind::TooDeep { limit }, self.peek().span));
        }
        if tree {
            self.depth = level;
        } else {
            self.parens = level;
        }
        Ok(())
    }

    fn parse_bp_inner(&mut self, min_bp: u8) -> Result<Item, ParseError> {
        let mut lhs = self.parse_prefix(min_bp)?;
        loop {
            let op = self.peek();
            let (lbp, rbp) = match op.kind {
                Tok::Arrow | Tok::Iff | Tok::Xor => (1, 1),
                Tok::Or => (2, 3),
                Tok::And => (3, 4),
                Tok::Until | Tok::Since | Tok::Unless => (4, 4),
                Tok::Lt | Tok::Le | Tok::Gt | Tok::Ge => (5, 6),
                Tok::Plus | Tok::Minus => (6, 7),
                Tok::Star | Tok::Slash => (7, 8),
                _ => break,
            };
            if lbp < min_bp {
                break;
            }
            self.bump();
            let interval = match op.kind {
                // Without an interval: the rest of the trace (until, unless) or the whole past
                // (since).
                Tok::Until | Tok::Since | Tok::Unless if self.peek().kind != Tok::LBracket => {
                    Some(Interval::ALL_FUTURE)
                }
                Tok::Until => Some(self.interval("after 'U'")?),
                Tok::Since => Some(self.interval("after 'S'")?),
                Tok::Unless => Some(self.interval("after 'W'")?),
                _ => None,
            };
            // A right-associative chain nests in the tree; a left-associative operand cannot
            // nest deeper than the few precedence levels above it without a counted operator.
            let rhs = if lbp == rbp { self.nested(rbp)? } else { self.parse_bp(rbp)? };
            lhs = self.infix(op, interval, lhs, rhs)?;
        }
        Ok(lhs)
    }

    fn parse_prefix(&mut self, min_bp: u8) -> Result<Item, ParseError> {
        let t = self.peek();
        match t.kind {
            Tok::Not => {
                self.bump();
                let operand = self.nested(CMP_BP)?;
                let f = self.formula(operand)?;
                let span = t.span.to(f.span);
                Ok(Item::Formula(Formula::new(FormulaKind::Not(Box::new(f)), span)))
            }
            Tok::Always | Tok::Eventually | Tok::Once | Tok::Historically => {
                self.bump();
                let context = match t.kind {
                    Tok::Always => "after 'G'",
                    Tok::Eventually => "after 'F'",
                    Tok::Once => "after 'once'",
                    _ => "after 'historically'",
                };
                // Without an interval: the whole past (once, historically) or the rest of the
                // trace (G, F).
                let interval = if self.peek().kind != Tok::LBracket {
                    Interval::ALL_PAST
                } else {
                    self.interval(context)?
                };
                let operand = self.nested(CMP_BP)?;
                let f = Box::new(self.formula(operand)?);
                let span = t.span.to(f.span);
                let kind = match t.kind {
                    Tok::Always => FormulaKind::Always(interval, f),
                    Tok::Eventually => FormulaKind::Eventually(interval, f),
                    Tok::Once => FormulaKind::Once(interval, f),
                    _ => FormulaKind::Historically(interval, f),
                };
                Ok(Item::Formula(Formula::new(kind, span)))
            }
            // RTAMT's one-step operators, written with the others: `prev` is weak (true before
            // the first sample), `next` too (true after the last), as RTAMT evaluates them.
            Tok::Prev | Tok::Next | Tok::Rise | Tok::Fall | Tok::StrongPrev | Tok::StrongNext => {
                self.bump();
                let operand = self.nested(CMP_BP)?;
                let f = self.formula(operand)?;
                let span = t.span.to(f.span);
                let one = Interval { lo: 1, hi: 1 };
                let node = |kind| Formula::new(kind, span);
                let kind = match t.kind {
                    Tok::Prev => FormulaKind::Historically(one, Box::new(f)),
                    Tok::Next => FormulaKind::Always(one, Box::new(f)),
                    // The strong forms are false where there is no such sample.
                    Tok::StrongPrev => FormulaKind::Once(one, Box::new(f)),
                    Tok::StrongNext => FormulaKind::Eventually(one, Box::new(f)),
                    // rise phi: phi now, and not at the sample before (none counts as not).
                    Tok::Rise => {
                        self.copied(f.size(), span)?;
                        let before = node(FormulaKind::Once(one, Box::new(f.clone())));
                        FormulaKind::And(flatten(f, node(FormulaKind::Not(Box::new(before))), true))
                    }
                    // fall phi: not phi now, and phi at the sample before (none counts as phi).
                    _ => {
                        self.copied(f.size(), span)?;
                        let before = node(FormulaKind::Historically(one, Box::new(f.clone())));
                        FormulaKind::And(flatten(node(FormulaKind::Not(Box::new(f))), before, true))
                    }
                };
                Ok(Item::Formula(node(kind)))
            }
            Tok::Minus => {
                // A run of minus signs is read in a loop: it folds into one sign.
                let mut negative = false;
                while self.peek().kind == Tok::Minus {
                    self.bump();
                    negative = !negative;
                }
                let operand = self.parse_bp(NEG_BP)?;
                let (e, span) = self.expr(operand)?;
                let e = if negative { negate(e) } else { e };
                Ok(Item::Expr(e, t.span.to(span)))
            }
            Tok::LParen => {
                self.bump();
                self.enter(false)?;
                let inner = self.parse_bp(0);
                self.parens -= 1;
                let inner = inner?;
                let close = self.expect(Tok::RParen, "to close '('")?;
                let span = t.span.to(close.span);
                Ok(match inner {
                    Item::Formula(f) => Item::Formula(Formula::new(f.kind, span)),
                    Item::Expr(e, _) => Item::Expr(e, span),
                })
            }
            Tok::Abs | Tok::Sqrt | Tok::Exp | Tok::Pow => {
                self.bump();
                let (open, close, comma) = match t.kind {
                    Tok::Abs => ("after 'abs'", "to close 'abs('", ""),
                    Tok::Sqrt => ("after 'sqrt'", "to close 'sqrt('", ""),
                    Tok::Exp => ("after 'exp'", "to close 'exp('", ""),
                    _ => ("after 'pow'", "to close 'pow('", "between the arguments of 'pow'"),
                };
                self.expect(Tok::LParen, open)?;
                let inner = self.nested(0)?;
                let (e, _) = self.expr(inner)?;
                let second = if t.kind == Tok::Pow {
                    self.expect(Tok::Comma, comma)?;
                    let inner = self.nested(0)?;
                    Some(self.expr(inner)?.0)
                } else {
                    None
                };
                let end = self.expect(Tok::RParen, close)?;
                let span = t.span.to(end.span);
                let e = function(t.kind, e, second).map_err(|kind| ParseError::new(kind, span))?;
                Ok(Item::Expr(e, span))
            }
            Tok::Number => {
                self.bump();
                let value: f64 = self
                    .text(t.span)
                    .parse()
                    .map_err(|_| ParseError::new(ParseErrorKind::BadNumber, t.span))?;
                if !value.is_finite() {
                    return Err(ParseError::new(ParseErrorKind::NumberOutOfRange, t.span));
                }
                Ok(Item::Expr(Expr::constant(value), t.span))
            }
            Tok::Ident => {
                self.bump();
                Ok(Item::Expr(Expr::signal(self.text(t.span), t.span), t.span))
            }
            Tok::Duration => Err(ParseError::new(ParseErrorKind::TimeOutsideInterval, t.span)),
            Tok::True | Tok::False => {
                self.bump();
                let kind = if t.kind == Tok::True { FormulaKind::True } else { FormulaKind::False };
                Ok(Item::Formula(Formula::new(kind, t.span)))
            }
            _ => {
                let want = if min_bp >= ARITH_BP { "an expression" } else { "a formula" };
                Err(self.unexpected(vec![want], ""))
            }
        }
    }

    /// `[lo,hi]` in whole steps.
    fn interval(&mut self, context: &'static str) -> Result<Interval, ParseError> {
        let open = self.expect(Tok::LBracket, context)?;
        let lo = self.bound("as interval lower bound")?;
        // RTAMT writes `[a:b]`.
        if self.peek().kind == Tok::Colon {
            self.bump();
        } else {
            self.expect(Tok::Comma, "after interval bound")?;
        }
        // `inf`: no upper bound (the rest of the trace, or the whole past), from `lo` on.
        let open_ended = self.peek().kind == Tok::Ident && self.text(self.peek().span) == "inf";
        let hi = if open_ended {
            self.bump();
            Interval::UNBOUNDED
        } else {
            self.bound("as interval upper bound")?
        };
        let close = self.expect(Tok::RBracket, "after interval bound")?;
        if hi < lo {
            return Err(ParseError::new(
                ParseErrorKind::ReversedInterval { lo, hi },
                open.span.to(close.span),
            ));
        }
        Ok(Interval { lo, hi })
    }

    fn bound(&mut self, context: &'static str) -> Result<u32, ParseError> {
        let kind = self.peek().kind;
        if kind != Tok::Number && kind != Tok::Duration {
            let want = if self.options.sampling_period.is_some() {
                "a whole number of steps or a time"
            } else {
                "a whole number of steps"
            };
            return Err(self.unexpected(vec![want], context));
        }
        let t = self.bump();
        let text = self.text(t.span);
        let too_large = || ParseError::new(ParseErrorKind::BoundTooLarge(text.to_owned()), t.span);
        // A time: a number with a unit, or a bare number in the default unit.
        let time = if kind == Tok::Duration {
            let digits = text.trim_end_matches(|c: char| c.is_ascii_alphabetic());
            let unit = lexer::UNITS.iter().find(|(u, _)| text[digits.len()..] == **u);
            Some((digits, unit.map_or(1.0, |(_, s)| *s)))
        } else {
            self.options.unit.map(|u| (text, u.seconds()))
        };
        let Some((digits, unit)) = time else {
            if !text.bytes().all(|b| b.is_ascii_digit()) {
                return Err(ParseError::new(
                    ParseErrorKind::BoundNotWhole(text.to_owned()),
                    t.span,
                ));
            }
            // `Interval::UNBOUNDED` is kept for operators written without an interval.
            return text
                .parse::<u32>()
                .ok()
                .filter(|&b| b < Interval::UNBOUNDED)
                .ok_or_else(too_large);
        };
        let Some(period) = self.options.sampling_period else {
            return Err(ParseError::new(
                ParseErrorKind::TimeWithoutPeriod(text.to_owned()),
                t.span,
            ));
        };
        let value: f64 =
            digits.parse().map_err(|_| ParseError::new(ParseErrorKind::BadNumber, t.span))?;
        let steps = value * unit / period;
        let whole = steps.round();
        // Room for the rounding of `value * unit / period` only (a few ulps of a count of
        // steps): half a step is an error at any size, and so is a bound below one step.
        if !steps.is_finite() || (steps - whole).abs() > 1e-12 * whole.max(1.0) {
            if steps.is_finite() && whole < f64::from(Interval::UNBOUNDED) {
                return Err(ParseError::new(
                    ParseErrorKind::BoundNotMultiple {
                        text: text.to_owned(),
                        period: format!("{period}"),
                    },
                    t.span,
                ));
            }
            return Err(too_large());
        }
        if whole >= f64::from(Interval::UNBOUNDED) {
            return Err(too_large());
        }
        Ok(whole as u32)
    }

    fn infix(
        &mut self,
        op: Token,
        interval: Option<Interval>,
        lhs: Item,
        rhs: Item,
    ) -> Result<Item, ParseError> {
        let span = lhs.span().to(rhs.span());
        let cmp = match op.kind {
            Tok::Lt => Some(Cmp::Lt),
            Tok::Le => Some(Cmp::Le),
            Tok::Gt => Some(Cmp::Gt),
            Tok::Ge => Some(Cmp::Ge),
            _ => None,
        };
        if let Some(cmp) = cmp {
            if let Item::Formula(f) = &lhs {
                let kind = if matches!(f.kind, FormulaKind::Predicate(_)) {
                    ParseErrorKind::ChainedComparison
                } else {
                    ParseErrorKind::ExpectedExpression
                };
                let at = if kind == ParseErrorKind::ChainedComparison { op.span } else { f.span };
                return Err(ParseError::new(kind, at));
            }
            let (lhs, _) = self.expr(lhs)?;
            let (rhs, _) = self.expr(rhs)?;
            let p = Predicate { lhs, cmp, rhs };
            return Ok(Item::Formula(Formula::new(FormulaKind::Predicate(p), span)));
        }
        match op.kind {
            Tok::Plus | Tok::Minus | Tok::Star | Tok::Slash => {
                let (a, a_span) = self.expr(lhs)?;
                let (b, b_span) = self.expr(rhs)?;
                let e = match op.kind {
                    Tok::Plus => add(a, b),
                    Tok::Minus => add(a, negate(b)),
                    Tok::Star => multiply(a, b),
                    _ => divide(a, b),
                }
                .map_err(|kind| ParseError::new(kind, a_span.to(b_span)))?;
                Ok(Item::Expr(e, span))
            }
            _ => {
                let a = self.formula(lhs)?;
                let b = self.formula(rhs)?;
                if self.options.rtamt {
                    match (op.kind, interval) {
                        (Tok::Iff | Tok::Xor, _) => {
                            let word = if op.kind == Tok::Xor { "xor" } else { "iff" };
                            return Err(ParseError::new(ParseErrorKind::RtamtIff(word), op.span));
                        }
                        (Tok::Until | Tok::Since | Tok::Unless, Some(i)) => {
                            return Ok(Item::Formula(self.rtamt_binary(op.kind, i, a, b, span)?));
                        }
                        _ => {}
                    }
                }
                let kind = match (op.kind, interval) {
                    (Tok::Arrow, _) => FormulaKind::Implies(Box::new(a), Box::new(b)),
                    (Tok::Iff, _) => FormulaKind::Iff(Box::new(a), Box::new(b)),
                    (Tok::Xor, _) => FormulaKind::Xor(Box::new(a), Box::new(b)),
                    (Tok::Until, Some(i)) => FormulaKind::Until(i, Box::new(a), Box::new(b)),
                    (Tok::Since, Some(i)) => FormulaKind::Since(i, Box::new(a), Box::new(b)),
                    (Tok::Unless, Some(i)) => FormulaKind::Unless(i, Box::new(a), Box::new(b)),
                    (Tok::And, _) => FormulaKind::And(flatten(a, b, true)),
                    _ => FormulaKind::Or(flatten(a, b, false)),
                };
                Ok(Item::Formula(Formula::new(kind, span)))
            }
        }
    }
}

impl Parser<'_> {
    /// Counts `n` more nodes copied by an expansion, within [`MAX_NODES`].
    fn copied(&mut self, n: usize, span: Span) -> Result<(), ParseError> {
        self.nodes = self.nodes.saturating_add(n);
        if self.nodes > MAX_NODES {
            return Err(ParseError::new(ParseErrorKind::TooLarge { limit: MAX_NODES }, span));
        }
        Ok(())
    }

    /// RTAMT's `p until[a,b] q`, `p since[a,b] q` or `p unless[a,b] q` in this crate's
    /// operators (see [`ParseOptions::rtamt`]).
    fn rtamt_binary(
        &mut self,
        op: Tok,
        i: Interval,
        p: Formula,
        q: Formula,
        span: Span,
    ) -> Result<Formula, ParseError> {
        let node = |kind| Formula::new(kind, span);
        let one = Interval { lo: 1, hi: 1 };
        if op == Tok::Unless {
            // always[0,b] p or p until[a,b] q, with RTAMT's until.
            self.copied(p.size(), span)?;
            let keep =
                if i.is_unbounded() { Interval::ALL_FUTURE } else { Interval { lo: 0, hi: i.hi } };
            let always = node(FormulaKind::Always(keep, Box::new(p.clone())));
            let until = self.rtamt_binary(Tok::Until, i, p, q, span)?;
            return Ok(node(FormulaKind::Or(flatten(always, until, false))));
        }
        // The witness's sample one step on (until) or back (since), false where there is none.
        let shifted = |q: Formula| {
            let inner = Box::new(q);
            node(if op == Tok::Until {
                FormulaKind::Eventually(one, inner)
            } else {
                FormulaKind::Once(one, inner)
            })
        };
        let binary = |i, p: Formula, q: Formula| {
            let (p, q) = (Box::new(p), Box::new(q));
            node(if op == Tok::Until {
                FormulaKind::Until(i, p, q)
            } else {
                FormulaKind::Since(i, p, q)
            })
        };
        // The window shifted one step back; an open end stays open.
        let back = |hi: u32| if i.is_unbounded() { hi } else { hi - 1 };
        if i.lo >= 1 {
            return Ok(binary(Interval { lo: i.lo - 1, hi: back(i.hi) }, p, shifted(q)));
        }
        if i.is_unbounded() {
            self.copied(q.size(), span)?;
            let rest = binary(Interval::ALL_FUTURE, p, shifted(q.clone()));
            return Ok(node(FormulaKind::Or(flatten(q, rest, false))));
        }
        if i.hi == 0 {
            return Ok(q);
        }
        self.copied(q.size(), span)?;
        let rest = binary(Interval { lo: 0, hi: i.hi - 1 }, p, shifted(q.clone()));
        Ok(node(FormulaKind::Or(flatten(q, rest, false))))
    }
}

/// Operands of `a & b` (or `a | b`), splicing in operands of the same connective. The left
/// operand's list is reused, so a long chain costs O(1) per operand.
fn flatten(a: Formula, b: Formula, conjunction: bool) -> Vec<Formula> {
    crate::ast::spliced([a, b], conjunction)
}

fn finite(x: f64) -> Result<f64, ParseErrorKind> {
    if x.is_finite() { Ok(unsigned_zero(x)) } else { Err(ParseErrorKind::Overflow) }
}

fn negate(mut e: Expr) -> Expr {
    for t in &mut e.terms {
        t.coeff = unsigned_zero(-t.coeff);
    }
    e.constant = unsigned_zero(-e.constant);
    e
}

fn add(mut a: Expr, b: Expr) -> Result<Expr, ParseErrorKind> {
    a.constant = finite(a.constant + b.constant)?;
    a.terms.extend(b.terms);
    Ok(a)
}

fn scale(mut e: Expr, k: f64) -> Result<Expr, ParseErrorKind> {
    for t in &mut e.terms {
        t.coeff = finite(t.coeff * k)?;
    }
    e.constant = finite(e.constant * k)?;
    Ok(e)
}

/// The expression `1 * atom`.
fn atom(atom: Atom) -> Expr {
    Expr { terms: vec![Term { coeff: 1.0, atom }], constant: 0.0 }
}

fn multiply(a: Expr, b: Expr) -> Result<Expr, ParseErrorKind> {
    if a.is_constant() {
        scale(b, a.constant)
    } else if b.is_constant() {
        scale(a, b.constant)
    } else {
        // A product of signals: monitored as written; the shield refuses it (not linear).
        Ok(atom(Atom::Mul(Box::new(a), Box::new(b))))
    }
}

/// `abs`, `sqrt`, `exp` of `e`, or `pow(e, second)`: folded when the arguments are constant.
fn function(kind: Tok, e: Expr, second: Option<Expr>) -> Result<Expr, ParseErrorKind> {
    let constant = e.is_constant() && second.as_ref().is_none_or(Expr::is_constant);
    if constant {
        let x = e.constant;
        let v = match (kind, &second) {
            (Tok::Abs, _) => x.abs(),
            (Tok::Sqrt, _) => x.sqrt(),
            (Tok::Exp, _) => x.exp(),
            (_, Some(y)) => x.powf(y.constant),
            (_, None) => x,
        };
        if v.is_nan() {
            return Err(ParseErrorKind::NotANumber);
        }
        return Ok(Expr::constant(finite(v)?));
    }
    let e = Box::new(e);
    Ok(atom(match (kind, second) {
        (Tok::Abs, _) => Atom::Abs(e),
        (Tok::Sqrt, _) => Atom::Sqrt(e),
        (Tok::Exp, _) => Atom::Exp(e),
        (_, Some(y)) => Atom::Pow(e, Box::new(y)),
        (_, None) => Atom::Abs(e),
    }))
}

fn divide(mut a: Expr, b: Expr) -> Result<Expr, ParseErrorKind> {
    if !b.is_constant() {
        // A quotient by a signal: monitored as written; the shield refuses it.
        return Ok(atom(Atom::Div(Box::new(a), Box::new(b))));
    }
    if b.constant == 0.0 {
        return Err(ParseErrorKind::DivisionByZero);
    }
    for t in &mut a.terms {
        t.coeff = finite(t.coeff / b.constant)?;
    }
    a.constant = finite(a.constant / b.constant)?;
    Ok(a)
}
