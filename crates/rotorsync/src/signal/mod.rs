//! Signals of time written as formulas in scenario files, e.g.
//! `"cos(0.01*pi*t)"`, `"u(t-25) + u(t-50)"`, `"0.01*ramp(t-10)"` or
//! `"if(t >= 25, cos(0.01*pi*t), 1)"`.
//!
//! A [`Formula`] is parsed once (constant-folded, then compiled to a flat
//! postfix bytecode) and evaluated every simulation step by
//! [`Formula::eval`], which neither allocates nor touches strings.
//!
//! # Syntax
//!
//! * numbers (`3`, `.5`, `2.`, `1e-3`), the variable `t`, the constants `pi`
//!   and `e`;
//! * `+ - * /`, `^` (right-associative, binds tighter than unary minus:
//!   `-t^2 = -(t^2)`, `2^3^2 = 2^9`), unary `-` and `+`, parentheses;
//! * comparisons `< <= > >= == !=` (lowest precedence, not chainable), worth
//!   1 or 0;
//! * `sin cos tan asin acos atan atan2(y, x) sinh cosh tanh exp ln log(=ln)
//!   log10 sqrt abs sign floor ceil min(a, b) max(a, b) pow(a, b)`;
//! * `u(x)` = `step(x)` = `heaviside(x)`: 1 for `x >= 0`, else 0;
//!   `ramp(x)` = `max(x, 0)`; `clamp(x, lo, hi)` = `min(max(x, lo), hi)`;
//!   `pulse(x, width)`: 1 for `0 <= x < width`, else 0;
//!   `if(cond, a, b)`: `a` where `cond != 0` (NaN counts as true), else `b`
//!   (only the chosen branch is evaluated);
//! * `sign(x)` is 1, -1 or 0 (and NaN for NaN); whitespace is free.
//!
//! # Derivative
//!
//! [`Formula::derivative`] is the symbolic d/dt, simplified. Jumps are
//! ignored (no Dirac distributions): the derivatives of `u`, `sign`, `floor`,
//! `ceil`, `pulse` and of the comparisons are 0. Further `abs' = sign`,
//! `ramp' = u`, `min(a,b)' = if(a <= b, a', b')`,
//! `max(a,b)' = if(a >= b, a', b')` and `if(c,a,b)' = if(c, a', b')`.
//!
//! Constant folding evaluates constant sub-expressions exactly as
//! [`Formula::eval`] would, but the simplifier also applies identities that
//! assume finite operands (`0*x = 0`, `0/x = 0`) and moves constant factors
//! of products to the front and merges them (`(2*x)*(3*y) = 6*(x*y)`), which
//! can differ from the literal text in the last bit. Integer powers `x^n`
//! (|n| <= 64) use `powi`, also within a few ulps of `powf`.

mod expr;
mod parser;
mod program;

use std::fmt;

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use self::expr::Expr;
use self::program::Program;

/// A formula could not be parsed. Its message quotes the formula, or for a
/// long one (more than [`FormulaError::QUOTED`] characters) an excerpt
/// around the column, and its length.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.describe())]
pub struct FormulaError {
    /// The formula text as given.
    pub formula: String,
    /// 1-based column (in characters) where the problem was found.
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

impl FormulaError {
    /// Longest formula quoted whole in a message [characters].
    pub const QUOTED: usize = 60;

    fn describe(&self) -> String {
        let n = self.formula.chars().count();
        let quoted = crate::limits::excerpt_at(&self.formula, self.column, Self::QUOTED);
        let length = if n > Self::QUOTED {
            format!(" ({n} characters)")
        } else {
            String::new()
        };
        format!(
            "in formula {quoted:?}{length} at column {}: {}",
            self.column, self.message
        )
    }
}

/// How [`Formula::eval`] computes the value.
#[derive(Clone)]
enum Code {
    Const(f64),
    T,
    Ops(Program),
    /// The bytecode would exceed its fixed stack: walk the tree.
    Tree,
}

/// A scalar function of time `t`, parsed from text once and evaluated fast.
///
/// Equality compares the simplified expressions, not the source text.
#[derive(Clone)]
pub struct Formula {
    source: String,
    expr: Expr,
    code: Code,
}

impl Formula {
    /// Parses a formula of `t` (see the [module docs](self) for the syntax).
    pub fn parse(src: &str) -> Result<Formula, FormulaError> {
        let expr = parser::parse(src)?;
        Ok(Formula::build(src.to_string(), expr))
    }

    /// The constant formula `c`.
    pub fn constant(c: f64) -> Formula {
        let expr = Expr::Num(c);
        Formula::build(expr.to_string(), expr)
    }

    fn build(source: String, expr: Expr) -> Formula {
        let code = match &expr {
            Expr::Num(c) => Code::Const(*c),
            Expr::T => Code::T,
            e => program::compile(e).map_or(Code::Tree, Code::Ops),
        };
        Formula { source, expr, code }
    }

    /// The value at time `t`. Hot path: no allocation.
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        match &self.code {
            Code::Const(c) => *c,
            Code::T => t,
            Code::Ops(p) => p.run(t),
            Code::Tree => self.expr.eval(t),
        }
    }

    /// The symbolic time derivative d/dt, simplified and constant-folded.
    ///
    /// Jumps are ignored: `u`, `sign`, `floor`, `ceil`, `pulse` and the
    /// comparisons have derivative 0; `abs' = sign`, `ramp' = u`;
    /// `min`, `max` and `if` take the derivative of the active branch through
    /// an `if()`. Its [`source`](Self::source) is a rendering that parses back
    /// to the same formula.
    pub fn derivative(&self) -> Formula {
        let d = self.expr.derivative();
        Formula::build(d.to_string(), d)
    }

    /// Largest bound on a derivative's size that
    /// [`Formula::checked_derivative`] builds [nodes].
    pub const MAX_DERIVATIVE_NODES: f64 = 20_000.0;

    /// [`Formula::derivative`], refused when its size (bounded in one pass
    /// over the formula, before anything is built) could exceed
    /// [`Formula::MAX_DERIVATIVE_NODES`]: a derivative can grow as the
    /// square of its formula (a long product), so that a file of long
    /// formulas would take minutes to load.
    ///
    /// # Errors
    /// The formula, and how large its derivative could be.
    pub fn checked_derivative(&self) -> Result<Formula, FormulaError> {
        let (_, bound) = self.expr.derivative_bound();
        if bound > Self::MAX_DERIVATIVE_NODES {
            return Err(FormulaError {
                formula: self.source.clone(),
                column: 1,
                message: format!(
                    "its time derivative (the rate reference) could have up to {} terms, more than {}: write it shorter",
                    crate::limits::num(bound),
                    Self::MAX_DERIVATIVE_NODES
                ),
            });
        }
        Ok(self.derivative())
    }

    /// The original text, or a rendering for constants and derivatives.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The value if the formula does not depend on `t` (after folding).
    pub fn as_constant(&self) -> Option<f64> {
        self.expr.as_num()
    }
}

impl Default for Formula {
    /// The constant 0.
    fn default() -> Formula {
        Formula::constant(0.0)
    }
}

impl From<f64> for Formula {
    fn from(c: f64) -> Formula {
        Formula::constant(c)
    }
}

impl std::str::FromStr for Formula {
    type Err = FormulaError;
    fn from_str(s: &str) -> Result<Formula, FormulaError> {
        Formula::parse(s)
    }
}

impl PartialEq for Formula {
    fn eq(&self, other: &Formula) -> bool {
        self.expr == other.expr
    }
}

impl fmt::Debug for Formula {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Formula")
            .field("source", &self.source)
            .field("simplified", &format_args!("{}", self.expr))
            .finish()
    }
}

impl fmt::Display for Formula {
    /// Writes the source text.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.source)
    }
}

impl Serialize for Formula {
    /// A number if the formula is constant, else its source text.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.as_constant() {
            Some(c) => s.serialize_f64(c),
            None => s.serialize_str(&self.source),
        }
    }
}

impl<'de> Deserialize<'de> for Formula {
    /// Accepts a number (integer or float) or a string holding a formula.
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Formula, D::Error> {
        d.deserialize_any(FormulaVisitor)
    }
}

struct FormulaVisitor;

impl Visitor<'_> for FormulaVisitor {
    type Value = Formula;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a number or a formula of t in a string, e.g. \"cos(0.01*pi*t)\"")
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Formula, E> {
        Ok(Formula::constant(v as f64))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Formula, E> {
        Ok(Formula::constant(v as f64))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Formula, E> {
        if !v.is_finite() {
            return Err(E::custom(format!("must be finite, got {v}")));
        }
        Ok(Formula::constant(v))
    }

    /// A formula that folds to a non-finite constant (`"1/0"`) is refused
    /// like the number itself.
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Formula, E> {
        let f = Formula::parse(v).map_err(E::custom)?;
        match f.as_constant() {
            Some(c) if !c.is_finite() => Err(E::custom(format!(
                "formula {:?} is the constant {c}: must be finite",
                crate::limits::excerpt(v, FormulaError::QUOTED)
            ))),
            _ => Ok(f),
        }
    }
}

#[cfg(test)]
mod tests;
