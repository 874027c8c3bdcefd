//! Lexer and recursive-descent parser for formula text.
//!
//! Grammar, lowest precedence first:
//!
//! ```text
//! expr    := sum [ ("<" | "<=" | ">" | ">=" | "==" | "!=") sum ]   (no chaining)
//! sum     := term { ("+" | "-") term }
//! term    := unary { ("*" | "/") unary }
//! unary   := ("-" | "+") unary | power
//! power   := primary [ "^" unary ]                                 (right-assoc.)
//! primary := number | "t" | "pi" | "e" | name "(" [ expr { "," expr } ] ")"
//!          | "(" expr ")"
//! ```

use std::f64::consts::{E, PI};

use super::FormulaError;
use super::expr::{Bin, Expr, Un, bin, cond, un};

/// Deepest recursion of the parser (parentheses, calls, unary chains).
const MAX_NESTING: usize = 100;
/// Deepest expression tree accepted (long operator chains nest too).
const MAX_DEPTH: usize = 256;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Tk<'a> {
    Num(f64),
    Ident(&'a str),
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    LParen,
    RParen,
    Comma,
    Cmp(Bin),
    End,
}

#[derive(Clone, Copy, Debug)]
struct Token<'a> {
    tk: Tk<'a>,
    /// Byte offset of the first character.
    pos: usize,
    /// The token's text (empty at the end).
    text: &'a str,
}

/// Builds an error at byte offset `pos` of `src`.
fn error(src: &str, pos: usize, message: String) -> FormulaError {
    let column = src.get(..pos).map_or(0, |s| s.chars().count()) + 1;
    FormulaError {
        formula: src.to_string(),
        column,
        message,
    }
}

fn lex(src: &str) -> Result<Vec<Token<'_>>, FormulaError> {
    let bytes = src.as_bytes();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let ch = src[i..].chars().next().unwrap_or(' ');
        if ch.is_whitespace() {
            i += ch.len_utf8();
            continue;
        }
        let start = i;
        let byte = bytes[i];
        let at = |k: usize| bytes.get(k).copied().unwrap_or(0);
        let tk = if byte.is_ascii_digit() || byte == b'.' {
            while at(i).is_ascii_digit() {
                i += 1;
            }
            if at(i) == b'.' {
                i += 1;
                while at(i).is_ascii_digit() {
                    i += 1;
                }
            }
            if !src[start..i].bytes().any(|b| b.is_ascii_digit()) {
                return Err(error(src, start, "expected digits around \".\"".into()));
            }
            if matches!(at(i), b'e' | b'E') {
                let mut j = i + 1;
                if matches!(at(j), b'+' | b'-') {
                    j += 1;
                }
                if !at(j).is_ascii_digit() {
                    return Err(error(
                        src,
                        start,
                        format!(
                            "invalid number {:?}: expected digits after the exponent \"e\"",
                            &src[start..j]
                        ),
                    ));
                }
                while at(j).is_ascii_digit() {
                    j += 1;
                }
                i = j;
            }
            match src[start..i].parse::<f64>() {
                Ok(x) => Tk::Num(x),
                Err(_) => {
                    return Err(error(
                        src,
                        start,
                        format!("invalid number {:?}", &src[start..i]),
                    ));
                }
            }
        } else if byte.is_ascii_alphabetic() || byte == b'_' {
            while at(i).is_ascii_alphanumeric() || at(i) == b'_' {
                i += 1;
            }
            Tk::Ident(&src[start..i])
        } else {
            let two = (byte, at(i + 1));
            let (tk, len) = match two {
                (b'<', b'=') => (Tk::Cmp(Bin::Le), 2),
                (b'>', b'=') => (Tk::Cmp(Bin::Ge), 2),
                (b'=', b'=') => (Tk::Cmp(Bin::Eq), 2),
                (b'!', b'=') => (Tk::Cmp(Bin::Ne), 2),
                (b'*', b'*') => {
                    return Err(error(
                        src,
                        start,
                        "\"**\" is not an operator; use \"^\" for powers".into(),
                    ));
                }
                (b'=', _) => {
                    return Err(error(
                        src,
                        start,
                        "unexpected \"=\"; use \"==\" to compare".into(),
                    ));
                }
                (b'<', _) => (Tk::Cmp(Bin::Lt), 1),
                (b'>', _) => (Tk::Cmp(Bin::Gt), 1),
                (b'+', _) => (Tk::Plus, 1),
                (b'-', _) => (Tk::Minus, 1),
                (b'*', _) => (Tk::Star, 1),
                (b'/', _) => (Tk::Slash, 1),
                (b'^', _) => (Tk::Caret, 1),
                (b'(', _) => (Tk::LParen, 1),
                (b')', _) => (Tk::RParen, 1),
                (b',', _) => (Tk::Comma, 1),
                _ => {
                    return Err(error(src, start, format!("unexpected character {ch:?}")));
                }
            };
            i += len;
            tk
        };
        toks.push(Token {
            tk,
            pos: start,
            text: &src[start..i],
        });
    }
    toks.push(Token {
        tk: Tk::End,
        pos: src.len(),
        text: "",
    });
    Ok(toks)
}

/// What a function name stands for.
#[derive(Clone, Copy)]
enum Func {
    Un(Un),
    Bin(Bin),
    Clamp,
    If,
}

impl Func {
    fn lookup(name: &str) -> Option<Func> {
        Some(match name {
            "sin" => Func::Un(Un::Sin),
            "cos" => Func::Un(Un::Cos),
            "tan" => Func::Un(Un::Tan),
            "asin" => Func::Un(Un::Asin),
            "acos" => Func::Un(Un::Acos),
            "atan" => Func::Un(Un::Atan),
            "sinh" => Func::Un(Un::Sinh),
            "cosh" => Func::Un(Un::Cosh),
            "tanh" => Func::Un(Un::Tanh),
            "exp" => Func::Un(Un::Exp),
            "ln" | "log" => Func::Un(Un::Ln),
            "log10" => Func::Un(Un::Log10),
            "sqrt" => Func::Un(Un::Sqrt),
            "abs" => Func::Un(Un::Abs),
            "sign" => Func::Un(Un::Sign),
            "floor" => Func::Un(Un::Floor),
            "ceil" => Func::Un(Un::Ceil),
            "u" | "step" | "heaviside" => Func::Un(Un::Step),
            "ramp" => Func::Un(Un::Ramp),
            "atan2" => Func::Bin(Bin::Atan2),
            "min" => Func::Bin(Bin::Min),
            "max" => Func::Bin(Bin::Max),
            "pow" => Func::Bin(Bin::Pow),
            "pulse" => Func::Bin(Bin::Pulse),
            "clamp" => Func::Clamp,
            "if" => Func::If,
            _ => return None,
        })
    }

    fn arity(self) -> usize {
        match self {
            Func::Un(_) => 1,
            Func::Bin(_) => 2,
            Func::Clamp | Func::If => 3,
        }
    }
}

/// A parsed sub-expression and the depth of its (unsimplified) tree.
struct Node {
    e: Expr,
    depth: usize,
}

struct Parser<'a> {
    src: &'a str,
    toks: Vec<Token<'a>>,
    i: usize,
    nesting: usize,
}

/// Parses `src` into a constant-folded expression tree.
pub(super) fn parse(src: &str) -> Result<Expr, FormulaError> {
    let toks = lex(src)?;
    let mut p = Parser {
        src,
        toks,
        i: 0,
        nesting: 0,
    };
    let node = p.expr()?;
    let tok = p.peek();
    if tok.tk != Tk::End {
        let message = if tok.tk == Tk::RParen {
            "unmatched \")\"".to_string()
        } else {
            let prev = p.toks[p.i - 1].tk;
            let implicit = matches!(prev, Tk::Num(_) | Tk::Ident(_) | Tk::RParen)
                && matches!(tok.tk, Tk::Num(_) | Tk::Ident(_) | Tk::LParen);
            format!(
                "expected an operator or end of input, found {}{}",
                p.describe(tok),
                if implicit {
                    " (implicit multiplication is not supported: write \"*\")"
                } else {
                    ""
                }
            )
        };
        return Err(p.err(tok.pos, message));
    }
    Ok(node.e)
}

impl<'a> Parser<'a> {
    fn peek(&self) -> Token<'a> {
        self.toks[self.i.min(self.toks.len() - 1)]
    }

    fn advance(&mut self) -> Token<'a> {
        let tok = self.peek();
        if tok.tk != Tk::End {
            self.i += 1;
        }
        tok
    }

    fn err(&self, pos: usize, message: String) -> FormulaError {
        error(self.src, pos, message)
    }

    fn describe(&self, tok: Token<'_>) -> String {
        match tok.tk {
            Tk::End => "end of input".to_string(),
            _ => format!("{:?}", tok.text),
        }
    }

    fn node(&self, e: Expr, depth: usize, pos: usize) -> Result<Node, FormulaError> {
        if depth > MAX_DEPTH {
            return Err(self.err(
                pos,
                format!("formula is too deeply nested (more than {MAX_DEPTH} levels)"),
            ));
        }
        Ok(Node { e, depth })
    }

    fn binary(&self, op: Bin, l: Node, r: Node, pos: usize) -> Result<Node, FormulaError> {
        let depth = 1 + l.depth.max(r.depth);
        self.node(bin(op, l.e, r.e), depth, pos)
    }

    /// `expr := sum [cmp sum]`
    fn expr(&mut self) -> Result<Node, FormulaError> {
        let l = self.sum()?;
        let Tk::Cmp(op) = self.peek().tk else {
            return Ok(l);
        };
        let pos = self.advance().pos;
        let r = self.sum()?;
        let next = self.peek();
        if let Tk::Cmp(_) = next.tk {
            return Err(self.err(
                next.pos,
                "comparisons cannot be chained; use parentheses".into(),
            ));
        }
        self.binary(op, l, r, pos)
    }

    /// `sum := term {(+|-) term}`
    fn sum(&mut self) -> Result<Node, FormulaError> {
        let mut l = self.term()?;
        loop {
            let op = match self.peek().tk {
                Tk::Plus => Bin::Add,
                Tk::Minus => Bin::Sub,
                _ => return Ok(l),
            };
            let pos = self.advance().pos;
            let r = self.term()?;
            l = self.binary(op, l, r, pos)?;
        }
    }

    /// `term := unary {(*|/) unary}`
    fn term(&mut self) -> Result<Node, FormulaError> {
        let mut l = self.unary()?;
        loop {
            let op = match self.peek().tk {
                Tk::Star => Bin::Mul,
                Tk::Slash => Bin::Div,
                _ => return Ok(l),
            };
            let pos = self.advance().pos;
            let r = self.unary()?;
            l = self.binary(op, l, r, pos)?;
        }
    }

    /// `unary := (-|+) unary | power`; also the recursion guard.
    fn unary(&mut self) -> Result<Node, FormulaError> {
        let tok = self.peek();
        if self.nesting >= MAX_NESTING {
            return Err(self.err(
                tok.pos,
                format!("formula is too deeply nested (more than {MAX_NESTING} levels)"),
            ));
        }
        self.nesting += 1;
        let result = match tok.tk {
            Tk::Minus => {
                self.advance();
                self.unary()
                    .and_then(|n| self.node(un(Un::Neg, n.e), n.depth + 1, tok.pos))
            }
            Tk::Plus => {
                self.advance();
                self.unary()
            }
            _ => self.power(),
        };
        self.nesting -= 1;
        result
    }

    /// `power := primary [^ unary]`
    fn power(&mut self) -> Result<Node, FormulaError> {
        let base = self.primary()?;
        if self.peek().tk != Tk::Caret {
            return Ok(base);
        }
        let pos = self.advance().pos;
        let exponent = self.unary()?;
        self.binary(Bin::Pow, base, exponent, pos)
    }

    fn primary(&mut self) -> Result<Node, FormulaError> {
        let tok = self.advance();
        match tok.tk {
            Tk::Num(x) => self.node(Expr::Num(x), 1, tok.pos),
            Tk::Ident(name) => self.identifier(name, tok.pos),
            Tk::LParen => {
                let inner = self.expr()?;
                let close = self.peek();
                if close.tk != Tk::RParen {
                    let open = self.src[..tok.pos].chars().count() + 1;
                    return Err(self.err(
                        close.pos,
                        format!(
                            "expected \")\" to close the \"(\" at column {open}, found {}",
                            self.describe(close)
                        ),
                    ));
                }
                self.advance();
                Ok(inner)
            }
            _ => Err(self.err(
                tok.pos,
                format!("expected an expression, found {}", self.describe(tok)),
            )),
        }
    }

    fn identifier(&mut self, name: &str, pos: usize) -> Result<Node, FormulaError> {
        let called = self.peek().tk == Tk::LParen;
        let value = match name {
            "t" => Some(Expr::T),
            "pi" => Some(Expr::Num(PI)),
            "e" => Some(Expr::Num(E)),
            _ => None,
        };
        if let Some(value) = value {
            if called {
                return Err(self.err(pos, format!("{name:?} is not a function")));
            }
            return self.node(value, 1, pos);
        }
        let Some(func) = Func::lookup(name) else {
            let message = if called {
                format!("unknown function {name:?}")
            } else {
                format!(
                    "unknown identifier {name:?} (the variable is \"t\", the constants \"pi\" and \"e\")"
                )
            };
            return Err(self.err(pos, message));
        };
        if !called {
            return Err(self.err(
                pos,
                format!("function {name:?} needs its arguments in parentheses, e.g. {name}(t)"),
            ));
        }
        self.advance(); // "("
        let mut args = Vec::with_capacity(3);
        if self.peek().tk == Tk::RParen {
            self.advance();
        } else {
            loop {
                args.push(self.expr()?);
                let tok = self.advance();
                match tok.tk {
                    Tk::Comma => {}
                    Tk::RParen => break,
                    _ => {
                        return Err(self.err(
                            tok.pos,
                            format!(
                                "expected \",\" or \")\" in the arguments of {name:?}, found {}",
                                self.describe(tok)
                            ),
                        ));
                    }
                }
            }
        }
        let arity = func.arity();
        if args.len() != arity {
            return Err(self.err(
                pos,
                format!(
                    "function {name:?} takes {arity} argument{}, found {}",
                    if arity == 1 { "" } else { "s" },
                    args.len()
                ),
            ));
        }
        let depth = 1 + args.iter().map(|a| a.depth).max().unwrap_or(0);
        let mut args = args.into_iter().map(|a| a.e);
        let mut next = || args.next().unwrap_or(Expr::Num(f64::NAN));
        match func {
            Func::Un(op) => self.node(un(op, next()), depth, pos),
            Func::Bin(op) => {
                let a = next();
                self.node(bin(op, a, next()), depth, pos)
            }
            Func::Clamp => {
                // clamp(x, lo, hi) = min(max(x, lo), hi)
                let (x, lo) = (next(), next());
                let hi = next();
                self.node(bin(Bin::Min, bin(Bin::Max, x, lo), hi), depth + 1, pos)
            }
            Func::If => {
                let (c, a) = (next(), next());
                self.node(cond(c, a, next()), depth, pos)
            }
        }
    }
}
