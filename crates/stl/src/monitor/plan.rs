//! A formula bound to a signal schema: names resolved to column indices, `->` rewritten as
//! `!a | b`, regions as `name >= 0`. Both monitors run this tree.

use crate::ast::{Atom, Cmp, Expr, Formula, FormulaKind};
use crate::error::{Error, Result};
use crate::span::Span;

/// A linear expression over column indices.
#[derive(Debug, Clone)]
pub(crate) struct Lin {
    pub(crate) constant: f64,
    pub(crate) terms: Vec<(f64, LinAtom)>,
}

#[derive(Debug, Clone)]
pub(crate) enum LinAtom {
    Column(usize),
    Abs(Lin),
    Sqrt(Lin),
    Exp(Lin),
    Mul(Lin, Lin),
    Div(Lin, Lin),
    Pow(Lin, Lin),
}

impl LinAtom {
    /// The atom's value on one sample.
    #[inline]
    fn at(&self, sample: &[f64]) -> f64 {
        match self {
            LinAtom::Column(k) => sample[*k],
            LinAtom::Abs(inner) => inner.at(sample).abs(),
            LinAtom::Sqrt(inner) => inner.at(sample).sqrt(),
            LinAtom::Exp(inner) => inner.at(sample).exp(),
            LinAtom::Mul(a, b) => a.at(sample) * b.at(sample),
            LinAtom::Div(a, b) => a.at(sample) / b.at(sample),
            LinAtom::Pow(a, b) => a.at(sample).powf(b.at(sample)),
        }
    }
}

impl Lin {
    /// The value on one sample (`sample[k]` is column `k`); the same operations, in the same
    /// order, as [`Lin::fill`], so both monitors give the same bits.
    #[inline]
    pub(crate) fn at(&self, sample: &[f64]) -> f64 {
        let mut v = self.constant;
        for (c, atom) in &self.terms {
            v += c * atom.at(sample);
        }
        v
    }

    /// `(c0, Some((c1, k)))` for `c0 + c1 * column k`, `(c0, None)` for a constant, `None`
    /// for anything else.
    pub(crate) fn affine(&self) -> Option<(f64, Option<(f64, usize)>)> {
        match self.terms.as_slice() {
            [] => Some((self.constant, None)),
            [(c, LinAtom::Column(k))] => Some((self.constant, Some((*c, *k)))),
            _ => None,
        }
    }
}

/// A node of the bound formula.
#[derive(Debug, Clone)]
pub(crate) enum Node {
    Const(bool),
    Pred {
        lhs: Lin,
        cmp: Cmp,
        rhs: Lin,
        span: Span,
    },
    Not(Box<Node>),
    And(Vec<Node>),
    Or(Vec<Node>),
    Always {
        lo: u64,
        hi: u64,
        child: Box<Node>,
    },
    Eventually {
        lo: u64,
        hi: u64,
        child: Box<Node>,
    },
    /// `once[lo,hi]`: the maximum over the samples `t - hi ..= t - lo` (cut at 0).
    Once {
        lo: u64,
        hi: u64,
        child: Box<Node>,
    },
    /// `historically[lo,hi]`: the minimum over the same samples.
    Historically {
        lo: u64,
        hi: u64,
        child: Box<Node>,
    },
    Until {
        lo: u64,
        hi: u64,
        lhs: Box<Node>,
        rhs: Box<Node>,
    },
    /// `lhs S[lo,hi] rhs`: the maximum over `t' in [t - hi, t - lo]` (cut at 0) of
    /// `min(rhs(t'), min of lhs over [t', t])`.
    Since {
        lo: u64,
        hi: u64,
        lhs: Box<Node>,
        rhs: Box<Node>,
    },
}

/// The most nodes a bound formula may have: `unless`, `iff` and `xor` repeat their operands,
/// so nesting them could otherwise grow the tree exponentially.
pub(crate) const MAX_NODES: usize = 1 << 20;

impl Node {
    /// How many nodes the tree has.
    pub(crate) fn size(&self) -> usize {
        1 + match self {
            Node::Const(_) | Node::Pred { .. } => 0,
            Node::Not(a)
            | Node::Always { child: a, .. }
            | Node::Eventually { child: a, .. }
            | Node::Once { child: a, .. }
            | Node::Historically { child: a, .. } => a.size(),
            Node::And(cs) | Node::Or(cs) => cs.iter().map(Node::size).sum(),
            Node::Until { lhs, rhs, .. } | Node::Since { lhs, rhs, .. } => lhs.size() + rhs.size(),
        }
    }
}

/// Resolves signal names against `names` (the columns of the traces to come).
pub(crate) struct Binder<'n, S> {
    pub(crate) names: &'n [S],
    /// Nodes built so far (see [`MAX_NODES`]).
    nodes: std::cell::Cell<usize>,
}

impl<'n, S: AsRef<str>> Binder<'n, S> {
    /// A binder to the columns `names`, which must be distinct: with a name given twice, the
    /// column a formula reads would be a matter of order.
    pub(crate) fn new(names: &'n [S]) -> Result<Self> {
        for (k, n) in names.iter().enumerate() {
            crate::trace::check_new_name(&names[..k], n.as_ref())?;
        }
        Ok(Binder { names, nodes: std::cell::Cell::new(0) })
    }

    fn column(&self, name: &str, span: Span) -> Result<usize> {
        self.names.iter().position(|n| n.as_ref() == name).ok_or_else(|| Error::UnknownSignal {
            name: name.to_owned(),
            span,
            suggestion: suggest(name, self.names),
            available: self.names.iter().map(|n| n.as_ref().to_owned()).collect(),
        })
    }

    fn lin(&self, e: &Expr) -> Result<Lin> {
        let mut terms = Vec::with_capacity(e.terms.len());
        for t in &e.terms {
            let atom = match &t.atom {
                Atom::Signal { name, span } => LinAtom::Column(self.column(name, *span)?),
                Atom::Abs(inner) => LinAtom::Abs(self.lin(inner)?),
                Atom::Sqrt(inner) => LinAtom::Sqrt(self.lin(inner)?),
                Atom::Exp(inner) => LinAtom::Exp(self.lin(inner)?),
                Atom::Mul(a, b) => LinAtom::Mul(self.lin(a)?, self.lin(b)?),
                Atom::Div(a, b) => LinAtom::Div(self.lin(a)?, self.lin(b)?),
                Atom::Pow(a, b) => LinAtom::Pow(self.lin(a)?, self.lin(b)?),
            };
            terms.push((t.coeff, atom));
        }
        Ok(Lin { constant: e.constant, terms })
    }

    /// Counts `n` more nodes of the formula at `span`, within [`MAX_NODES`].
    fn count(&self, n: usize, span: Span) -> Result<()> {
        let total = self.nodes.get().saturating_add(n);
        if total > MAX_NODES {
            return Err(Error::TooLarge { limit: MAX_NODES, span });
        }
        self.nodes.set(total);
        Ok(())
    }

    pub(crate) fn bind(&self, f: &Formula) -> Result<Node> {
        self.count(1, f.span)?;
        Ok(match &f.kind {
            FormulaKind::True => Node::Const(true),
            FormulaKind::False => Node::Const(false),
            FormulaKind::Region(name) => Node::Pred {
                lhs: Lin {
                    constant: 0.0,
                    terms: vec![(1.0, LinAtom::Column(self.column(name, f.span)?))],
                },
                cmp: Cmp::Ge,
                rhs: Lin { constant: 0.0, terms: Vec::new() },
                span: f.span,
            },
            FormulaKind::Predicate(p) => Node::Pred {
                lhs: self.lin(&p.lhs)?,
                cmp: p.cmp,
                rhs: self.lin(&p.rhs)?,
                span: f.span,
            },
            FormulaKind::Not(a) => Node::Not(Box::new(self.bind(a)?)),
            FormulaKind::And(fs) => {
                Node::And(fs.iter().map(|c| self.bind(c)).collect::<Result<_>>()?)
            }
            FormulaKind::Or(fs) => {
                Node::Or(fs.iter().map(|c| self.bind(c)).collect::<Result<_>>()?)
            }
            FormulaKind::Implies(a, b) => {
                Node::Or(vec![Node::Not(Box::new(self.bind(a)?)), self.bind(b)?])
            }
            FormulaKind::Always(i, a) => {
                Node::Always { lo: i.lo.into(), hi: i.hi.into(), child: Box::new(self.bind(a)?) }
            }
            FormulaKind::Eventually(i, a) => Node::Eventually {
                lo: i.lo.into(),
                hi: i.hi.into(),
                child: Box::new(self.bind(a)?),
            },
            FormulaKind::Once(i, a) => {
                Node::Once { lo: i.lo.into(), hi: i.hi.into(), child: Box::new(self.bind(a)?) }
            }
            FormulaKind::Historically(i, a) => Node::Historically {
                lo: i.lo.into(),
                hi: i.hi.into(),
                child: Box::new(self.bind(a)?),
            },
            FormulaKind::Until(i, a, b) => Node::Until {
                lo: i.lo.into(),
                hi: i.hi.into(),
                lhs: Box::new(self.bind(a)?),
                rhs: Box::new(self.bind(b)?),
            },
            FormulaKind::Since(i, a, b) => Node::Since {
                lo: i.lo.into(),
                hi: i.hi.into(),
                lhs: Box::new(self.bind(a)?),
                rhs: Box::new(self.bind(b)?),
            },
            // G[0,b] p | p U[a,b] q
            FormulaKind::Unless(i, a, b) => {
                let p = self.bind(a)?;
                self.count(p.size(), f.span)?;
                Node::Or(vec![
                    Node::Always { lo: 0, hi: i.hi.into(), child: Box::new(p.clone()) },
                    Node::Until {
                        lo: i.lo.into(),
                        hi: i.hi.into(),
                        lhs: Box::new(p),
                        rhs: Box::new(self.bind(b)?),
                    },
                ])
            }
            FormulaKind::Iff(a, b) => self.iff(a, b, f.span)?,
            FormulaKind::Xor(a, b) => Node::Not(Box::new(self.iff(a, b, f.span)?)),
        })
    }

    /// `(a & b) | (!a & !b)`.
    fn iff(&self, a: &Formula, b: &Formula, span: Span) -> Result<Node> {
        let (a, b) = (self.bind(a)?, self.bind(b)?);
        self.count(a.size() + b.size(), span)?;
        let not = |n: &Node| Node::Not(Box::new(n.clone()));
        let negated = Node::And(vec![not(&a), not(&b)]);
        Ok(Node::Or(vec![Node::And(vec![a, b]), negated]))
    }
}

/// The closest name in `names` to `name`, if it is close enough to be a likely typo.
pub(crate) fn suggest<S: AsRef<str>>(name: &str, names: &[S]) -> Option<String> {
    // Short names are too easy to confuse: `z` is not a typo of `x`.
    let limit = name.chars().count() / 3;
    names
        .iter()
        .map(|n| (strsim::levenshtein(name, n.as_ref()), n.as_ref()))
        .filter(|(d, _)| *d > 0 && *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, n)| n.to_owned())
}
