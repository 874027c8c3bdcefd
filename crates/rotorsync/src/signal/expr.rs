//! The expression tree behind a [`Formula`](super::Formula): node types,
//! constant-folding constructors, the symbolic derivative and the rendering
//! back to formula text.
//!
//! Every tree is built through [`un`], [`bin`] and [`cond`], which fold
//! constant sub-expressions and apply a few exact identities (`x + 0`, `1*x`,
//! `x^1`, `--x`, …), and move constant factors of products to the front. The
//! simplifications assume finite operands: `0*x` folds to `0` even though
//! `0*inf` is NaN.

use std::f64::consts::LN_10;
use std::fmt;

/// A one-argument operation: unary minus or a one-argument function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Un {
    Neg,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Ln,
    Log10,
    Sqrt,
    Abs,
    Sign,
    Floor,
    Ceil,
    /// Heaviside step: 1 for x >= 0, else 0.
    Step,
    /// max(x, 0).
    Ramp,
}

impl Un {
    /// The value of the operation at `x`.
    #[inline]
    pub(super) fn apply(self, x: f64) -> f64 {
        match self {
            Un::Neg => -x,
            Un::Sin => x.sin(),
            Un::Cos => x.cos(),
            Un::Tan => x.tan(),
            Un::Asin => x.asin(),
            Un::Acos => x.acos(),
            Un::Atan => x.atan(),
            Un::Sinh => x.sinh(),
            Un::Cosh => x.cosh(),
            Un::Tanh => x.tanh(),
            Un::Exp => x.exp(),
            Un::Ln => x.ln(),
            Un::Log10 => x.log10(),
            Un::Sqrt => x.sqrt(),
            Un::Abs => x.abs(),
            Un::Sign => {
                if x > 0.0 {
                    1.0
                } else if x < 0.0 {
                    -1.0
                } else {
                    x // ±0 stays ±0, NaN stays NaN
                }
            }
            Un::Floor => x.floor(),
            Un::Ceil => x.ceil(),
            Un::Step => {
                if x >= 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Un::Ramp => {
                if x > 0.0 {
                    x
                } else {
                    0.0
                }
            }
        }
    }

    /// The canonical function name used when rendering (unused for `Neg`).
    fn name(self) -> &'static str {
        match self {
            Un::Neg => "-",
            Un::Sin => "sin",
            Un::Cos => "cos",
            Un::Tan => "tan",
            Un::Asin => "asin",
            Un::Acos => "acos",
            Un::Atan => "atan",
            Un::Sinh => "sinh",
            Un::Cosh => "cosh",
            Un::Tanh => "tanh",
            Un::Exp => "exp",
            Un::Ln => "ln",
            Un::Log10 => "log10",
            Un::Sqrt => "sqrt",
            Un::Abs => "abs",
            Un::Sign => "sign",
            Un::Floor => "floor",
            Un::Ceil => "ceil",
            Un::Step => "u",
            Un::Ramp => "ramp",
        }
    }
}

/// A two-argument operation: an infix operator or a two-argument function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Bin {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    /// atan2(y, x).
    Atan2,
    Min,
    Max,
    /// pulse(x, width): 1 for 0 <= x < width, else 0.
    Pulse,
}

/// Precedence of comparisons (lowest).
const P_CMP: u8 = 1;
/// Precedence of `+` and `-`.
const P_ADD: u8 = 2;
/// Precedence of `*` and `/`.
const P_MUL: u8 = 3;
/// Precedence of unary minus (and of a negative literal).
const P_NEG: u8 = 4;
/// Precedence of `^`.
const P_POW: u8 = 5;
/// Precedence of atoms: numbers, `t`, calls, parenthesised text.
const P_ATOM: u8 = 6;

#[inline]
fn truth(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

impl Bin {
    /// The value of the operation at `(a, b)`.
    #[inline]
    pub(super) fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            Bin::Add => a + b,
            Bin::Sub => a - b,
            Bin::Mul => a * b,
            Bin::Div => a / b,
            Bin::Pow => a.powf(b),
            Bin::Lt => truth(a < b),
            Bin::Le => truth(a <= b),
            Bin::Gt => truth(a > b),
            Bin::Ge => truth(a >= b),
            Bin::Eq => truth(a == b),
            Bin::Ne => truth(a != b),
            Bin::Atan2 => a.atan2(b),
            Bin::Min => a.min(b),
            Bin::Max => a.max(b),
            Bin::Pulse => truth(a >= 0.0 && a < b),
        }
    }

    /// Precedence when infix, [`P_ATOM`] when rendered as a call.
    fn prec(self) -> u8 {
        match self {
            Bin::Add | Bin::Sub => P_ADD,
            Bin::Mul | Bin::Div => P_MUL,
            Bin::Pow => P_POW,
            Bin::Lt | Bin::Le | Bin::Gt | Bin::Ge | Bin::Eq | Bin::Ne => P_CMP,
            Bin::Atan2 | Bin::Min | Bin::Max | Bin::Pulse => P_ATOM,
        }
    }

    /// The operator text (infix) or the function name (call).
    fn symbol(self) -> &'static str {
        match self {
            Bin::Add => " + ",
            Bin::Sub => " - ",
            Bin::Mul => "*",
            Bin::Div => "/",
            Bin::Pow => "^",
            Bin::Lt => " < ",
            Bin::Le => " <= ",
            Bin::Gt => " > ",
            Bin::Ge => " >= ",
            Bin::Eq => " == ",
            Bin::Ne => " != ",
            Bin::Atan2 => "atan2",
            Bin::Min => "min",
            Bin::Max => "max",
            Bin::Pulse => "pulse",
        }
    }
}

/// A node of the expression tree.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Expr {
    /// A constant.
    Num(f64),
    /// The time variable `t`.
    T,
    /// A one-argument operation.
    Un(Un, Box<Expr>),
    /// A two-argument operation.
    Bin(Bin, Box<Expr>, Box<Expr>),
    /// `if(cond, a, b)`: `a` where `cond != 0` (NaN counts as true), else `b`.
    If(Box<Expr>, Box<Expr>, Box<Expr>),
}

impl Expr {
    /// The constant value, if the node is a constant.
    #[inline]
    pub(super) fn as_num(&self) -> Option<f64> {
        match self {
            Expr::Num(x) => Some(*x),
            _ => None,
        }
    }

    fn is_num(&self, v: f64) -> bool {
        matches!(self, Expr::Num(x) if *x == v)
    }

    /// Recursive evaluation (used when the bytecode would not fit its stack).
    pub(super) fn eval(&self, t: f64) -> f64 {
        match self {
            Expr::Num(x) => *x,
            Expr::T => t,
            Expr::Un(op, a) => op.apply(a.eval(t)),
            Expr::Bin(op, a, b) => op.apply(a.eval(t), b.eval(t)),
            Expr::If(c, a, b) => {
                if c.eval(t) != 0.0 {
                    a.eval(t)
                } else {
                    b.eval(t)
                }
            }
        }
    }

    /// Symbolic d/dt, simplified. Rules beyond the usual calculus:
    /// `u'`, `sign'`, `floor'`, `ceil'`, `pulse'` and the comparisons are 0
    /// (the Dirac distributions at the jumps are ignored), `abs' = sign`,
    /// `ramp' = u`, `min(a,b)' = if(a <= b, a', b')`,
    /// `max(a,b)' = if(a >= b, a', b')`, `if(c,a,b)' = if(c, a', b')`.
    pub(super) fn derivative(&self) -> Expr {
        match self {
            Expr::Num(_) => Expr::Num(0.0),
            Expr::T => Expr::Num(1.0),
            Expr::Un(op, a) => un_derivative(self, *op, a),
            Expr::Bin(op, a, b) => bin_derivative(self, *op, a, b),
            Expr::If(c, a, b) => cond((**c).clone(), a.derivative(), b.derivative()),
        }
    }

    /// `(nodes of this tree, an upper bound on the nodes of its derivative
    /// before simplification)`, in one pass and without building it: sums
    /// and signs carry the derivatives of their operands, products,
    /// quotients and functions copy their operands once or twice, powers,
    /// `min`, `max`, `atan2` and `if` copy the whole node. Counted in `f64`
    /// so that no formula can overflow it.
    pub(super) fn derivative_bound(&self) -> (f64, f64) {
        match self {
            Expr::Num(_) | Expr::T => (1.0, 1.0),
            Expr::Un(op, a) => {
                let (sa, da) = a.derivative_bound();
                let d = match op {
                    Un::Neg => da + 1.0,
                    Un::Sign | Un::Floor | Un::Ceil | Un::Step => 1.0,
                    _ => da + 2.0 * sa + 8.0,
                };
                (sa + 1.0, d)
            }
            Expr::Bin(op, a, b) => {
                let ((sa, da), (sb, db)) = (a.derivative_bound(), b.derivative_bound());
                let s = sa + sb + 1.0;
                let d = match op {
                    Bin::Add | Bin::Sub => da + db + 1.0,
                    Bin::Mul | Bin::Div => da + db + 2.0 * (sa + sb) + 5.0,
                    Bin::Lt | Bin::Le | Bin::Gt | Bin::Ge | Bin::Eq | Bin::Ne | Bin::Pulse => 1.0,
                    _ => da + db + 3.0 * s + 10.0,
                };
                (s, d)
            }
            Expr::If(c, a, b) => {
                let (sc, _) = c.derivative_bound();
                let ((sa, da), (sb, db)) = (a.derivative_bound(), b.derivative_bound());
                (sc + sa + sb + 1.0, sc + da + db + 1.0)
            }
        }
    }

    /// Rendering precedence of this node.
    fn prec(&self) -> u8 {
        match self {
            Expr::Num(x) if x.is_finite() && x.is_sign_negative() => P_NEG,
            Expr::Num(_) | Expr::T | Expr::If(..) => P_ATOM,
            Expr::Un(Un::Neg, _) => P_NEG,
            Expr::Un(..) => P_ATOM,
            Expr::Bin(op, ..) => op.prec(),
        }
    }
}

/// The derivative of `whole = op(a)`.
fn un_derivative(whole: &Expr, op: Un, a: &Expr) -> Expr {
    let da = a.derivative();
    if da.is_num(0.0) {
        return Expr::Num(0.0);
    }
    let a = a.clone();
    let sq = |x: Expr| bin(Bin::Pow, x, Expr::Num(2.0));
    // Either `factor * a'` or `a' / divisor`.
    enum Chain {
        Times(Expr),
        Over(Expr),
    }
    let chain = match op {
        Un::Neg => return un(Un::Neg, da),
        Un::Sign | Un::Floor | Un::Ceil | Un::Step => return Expr::Num(0.0),
        Un::Sin => Chain::Times(un(Un::Cos, a)),
        Un::Cos => Chain::Times(un(Un::Neg, un(Un::Sin, a))),
        Un::Tan => Chain::Over(sq(un(Un::Cos, a))),
        Un::Asin => Chain::Over(un(Un::Sqrt, bin(Bin::Sub, Expr::Num(1.0), sq(a)))),
        Un::Acos => {
            return un(
                Un::Neg,
                bin(
                    Bin::Div,
                    da,
                    un(Un::Sqrt, bin(Bin::Sub, Expr::Num(1.0), sq(a))),
                ),
            );
        }
        Un::Atan => Chain::Over(bin(Bin::Add, Expr::Num(1.0), sq(a))),
        Un::Sinh => Chain::Times(un(Un::Cosh, a)),
        Un::Cosh => Chain::Times(un(Un::Sinh, a)),
        Un::Tanh => Chain::Over(sq(un(Un::Cosh, a))),
        Un::Exp => Chain::Times(whole.clone()),
        Un::Ln => Chain::Over(a),
        Un::Log10 => Chain::Over(bin(Bin::Mul, Expr::Num(LN_10), a)),
        Un::Sqrt => Chain::Over(bin(Bin::Mul, Expr::Num(2.0), whole.clone())),
        Un::Abs => Chain::Times(un(Un::Sign, a)),
        Un::Ramp => Chain::Times(un(Un::Step, a)),
    };
    match chain {
        Chain::Times(f) => bin(Bin::Mul, f, da),
        Chain::Over(d) => bin(Bin::Div, da, d),
    }
}

/// The derivative of `whole = op(a, b)`.
fn bin_derivative(whole: &Expr, op: Bin, a: &Expr, b: &Expr) -> Expr {
    let sq = |x: Expr| bin(Bin::Pow, x, Expr::Num(2.0));
    match op {
        Bin::Lt | Bin::Le | Bin::Gt | Bin::Ge | Bin::Eq | Bin::Ne | Bin::Pulse => Expr::Num(0.0),
        Bin::Add => bin(Bin::Add, a.derivative(), b.derivative()),
        Bin::Sub => bin(Bin::Sub, a.derivative(), b.derivative()),
        Bin::Mul => bin(
            Bin::Add,
            bin(Bin::Mul, a.derivative(), b.clone()),
            bin(Bin::Mul, a.clone(), b.derivative()),
        ),
        Bin::Div => {
            let (da, db) = (a.derivative(), b.derivative());
            if db.is_num(0.0) {
                bin(Bin::Div, da, b.clone())
            } else {
                bin(
                    Bin::Div,
                    bin(
                        Bin::Sub,
                        bin(Bin::Mul, da, b.clone()),
                        bin(Bin::Mul, a.clone(), db),
                    ),
                    sq(b.clone()),
                )
            }
        }
        Bin::Pow => {
            if let Some(c) = b.as_num() {
                // (a^c)' = c * a^(c-1) * a'
                bin(
                    Bin::Mul,
                    bin(
                        Bin::Mul,
                        Expr::Num(c),
                        bin(Bin::Pow, a.clone(), Expr::Num(c - 1.0)),
                    ),
                    a.derivative(),
                )
            } else if let Some(c) = a.as_num() {
                // (c^b)' = c^b * ln(c) * b'
                bin(
                    Bin::Mul,
                    bin(Bin::Mul, Expr::Num(c.ln()), whole.clone()),
                    b.derivative(),
                )
            } else {
                // (a^b)' = a^b * (b' ln a + b a' / a)
                bin(
                    Bin::Mul,
                    whole.clone(),
                    bin(
                        Bin::Add,
                        bin(Bin::Mul, b.derivative(), un(Un::Ln, a.clone())),
                        bin(
                            Bin::Div,
                            bin(Bin::Mul, b.clone(), a.derivative()),
                            a.clone(),
                        ),
                    ),
                )
            }
        }
        Bin::Atan2 => {
            // atan2(y, x)' = (x y' - y x') / (x^2 + y^2)
            let (y, x) = (a, b);
            bin(
                Bin::Div,
                bin(
                    Bin::Sub,
                    bin(Bin::Mul, x.clone(), y.derivative()),
                    bin(Bin::Mul, y.clone(), x.derivative()),
                ),
                bin(Bin::Add, sq(x.clone()), sq(y.clone())),
            )
        }
        Bin::Min => cond(
            bin(Bin::Le, a.clone(), b.clone()),
            a.derivative(),
            b.derivative(),
        ),
        Bin::Max => cond(
            bin(Bin::Ge, a.clone(), b.clone()),
            a.derivative(),
            b.derivative(),
        ),
    }
}

/// `op(a)`, constant-folded and simplified.
pub(super) fn un(op: Un, a: Expr) -> Expr {
    if let Some(x) = a.as_num() {
        return Expr::Num(op.apply(x));
    }
    if op != Un::Neg {
        return Expr::Un(op, Box::new(a));
    }
    match a {
        Expr::Un(Un::Neg, x) => *x,
        Expr::Bin(Bin::Sub, x, y) => Expr::Bin(Bin::Sub, y, x),
        Expr::Bin(Bin::Mul, c, x) => match c.as_num() {
            Some(c) => Expr::Bin(Bin::Mul, Box::new(Expr::Num(-c)), x),
            None => Expr::Un(Un::Neg, Box::new(Expr::Bin(Bin::Mul, c, x))),
        },
        a => Expr::Un(Un::Neg, Box::new(a)),
    }
}

/// `op(a, b)`, constant-folded and simplified.
pub(super) fn bin(op: Bin, a: Expr, b: Expr) -> Expr {
    let (na, nb) = (a.as_num(), b.as_num());
    if let (Some(x), Some(y)) = (na, nb) {
        return Expr::Num(op.apply(x, y));
    }
    match op {
        Bin::Add => {
            if na == Some(0.0) {
                return b;
            }
            if nb == Some(0.0) {
                return a;
            }
            if let Some(y) = nb.filter(|y| *y < 0.0) {
                return Expr::Bin(Bin::Sub, Box::new(a), Box::new(Expr::Num(-y)));
            }
            if let Expr::Un(Un::Neg, y) = b {
                return bin(Bin::Sub, a, *y);
            }
            if let Expr::Un(Un::Neg, x) = a {
                return bin(Bin::Sub, b, *x);
            }
            if let Some((c, x)) = negative_multiple(&b) {
                return Expr::Bin(Bin::Sub, Box::new(a), Box::new(mul_const(-c, x)));
            }
            if let Some((c, x)) = negative_multiple(&a) {
                return Expr::Bin(Bin::Sub, Box::new(b), Box::new(mul_const(-c, x)));
            }
        }
        Bin::Sub => {
            if nb == Some(0.0) {
                return a;
            }
            if na == Some(0.0) {
                return un(Un::Neg, b);
            }
            if let Some(y) = nb.filter(|y| *y < 0.0) {
                return Expr::Bin(Bin::Add, Box::new(a), Box::new(Expr::Num(-y)));
            }
            if let Expr::Un(Un::Neg, y) = b {
                return bin(Bin::Add, a, *y);
            }
            if let Some((c, y)) = negative_multiple(&b) {
                return Expr::Bin(Bin::Add, Box::new(a), Box::new(mul_const(-c, y)));
            }
        }
        Bin::Mul => {
            if na == Some(0.0) || nb == Some(0.0) {
                return Expr::Num(0.0);
            }
            if nb.is_some() {
                return bin(Bin::Mul, b, a); // constant factor first
            }
            match na {
                Some(1.0) => return b,
                Some(-1.0) => return un(Un::Neg, b),
                Some(c) => {
                    if let Expr::Bin(Bin::Mul, d, x) = &b
                        && let Some(d) = d.as_num()
                    {
                        return bin(Bin::Mul, Expr::Num(c * d), (**x).clone());
                    }
                    if let Expr::Un(Un::Neg, x) = &b {
                        return bin(Bin::Mul, Expr::Num(-c), (**x).clone());
                    }
                }
                None => {
                    if let (Expr::Un(Un::Neg, x), Expr::Un(Un::Neg, y)) = (&a, &b) {
                        return bin(Bin::Mul, (**x).clone(), (**y).clone());
                    }
                    // pull constant factors to the front: (c*x)*y = c*(x*y)
                    if let Expr::Bin(Bin::Mul, c, x) = &a
                        && let Some(c) = c.as_num()
                    {
                        return bin(Bin::Mul, Expr::Num(c), bin(Bin::Mul, (**x).clone(), b));
                    }
                    if let Expr::Bin(Bin::Mul, d, y) = &b
                        && let Some(d) = d.as_num()
                    {
                        return bin(Bin::Mul, Expr::Num(d), bin(Bin::Mul, a, (**y).clone()));
                    }
                }
            }
        }
        Bin::Div => {
            if na == Some(0.0) {
                return Expr::Num(0.0);
            }
            match nb {
                Some(1.0) => return a,
                Some(-1.0) => return un(Un::Neg, a),
                _ => {}
            }
        }
        Bin::Pow => {
            if nb == Some(1.0) {
                return a;
            }
            if nb == Some(0.0) || na == Some(1.0) {
                return Expr::Num(1.0);
            }
        }
        _ => {}
    }
    Expr::Bin(op, Box::new(a), Box::new(b))
}

/// `(c, x)` when `e` is `c*x` with a constant `c < 0`.
fn negative_multiple(e: &Expr) -> Option<(f64, &Expr)> {
    match e {
        Expr::Bin(Bin::Mul, c, x) => c.as_num().filter(|c| *c < 0.0).map(|c| (c, &**x)),
        _ => None,
    }
}

/// `c*x` for a constant `c` and a non-constant, already simplified `x`.
fn mul_const(c: f64, x: &Expr) -> Expr {
    bin(Bin::Mul, Expr::Num(c), x.clone())
}

/// `if(c, a, b)`, folded when the condition is constant or both branches
/// are the same.
pub(super) fn cond(c: Expr, a: Expr, b: Expr) -> Expr {
    if let Some(x) = c.as_num() {
        return if x != 0.0 { a } else { b };
    }
    if a == b {
        return a;
    }
    Expr::If(Box::new(c), Box::new(a), Box::new(b))
}

/// Writes a number so that it parses back to the same value.
pub(super) fn write_num(f: &mut fmt::Formatter<'_>, x: f64) -> fmt::Result {
    if x.is_nan() {
        f.write_str("(0/0)")
    } else if x.is_infinite() {
        f.write_str(if x > 0.0 { "(1/0)" } else { "(-1/0)" })
    } else if x == x.trunc() && x.abs() < 1e16 {
        write!(f, "{x}")
    } else {
        write!(f, "{x:?}")
    }
}

fn write_child(f: &mut fmt::Formatter<'_>, e: &Expr, parens: bool) -> fmt::Result {
    if parens {
        write!(f, "({e})")
    } else {
        write!(f, "{e}")
    }
}

impl fmt::Display for Expr {
    /// Renders formula text that parses back to the same tree.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expr::Num(x) => write_num(f, *x),
            Expr::T => f.write_str("t"),
            Expr::Un(Un::Neg, a) => {
                f.write_str("-")?;
                write_child(f, a, a.prec() < P_NEG)
            }
            Expr::Un(op, a) => write!(f, "{}({a})", op.name()),
            Expr::Bin(op, a, b) => {
                let p = op.prec();
                if p == P_ATOM {
                    return write!(f, "{}({a}, {b})", op.symbol());
                }
                let (left_parens, right_parens) = match p {
                    // base is a primary, exponent is a unary expression
                    P_POW => (a.prec() < P_ATOM, b.prec() < P_NEG),
                    // comparisons do not chain
                    P_CMP => (a.prec() <= P_CMP, b.prec() <= P_CMP),
                    // left-associative: keep the tree's grouping on the right
                    _ => (a.prec() < p, b.prec() <= p),
                };
                write_child(f, a, left_parens)?;
                f.write_str(op.symbol())?;
                write_child(f, b, right_parens)
            }
            Expr::If(c, a, b) => write!(f, "if({c}, {a}, {b})"),
        }
    }
}
