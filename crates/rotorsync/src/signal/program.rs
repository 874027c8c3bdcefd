//! Flat postfix bytecode for the hot path.
//!
//! The top of the value stack lives in a local (`acc`); the rest is a
//! fixed-size array on the machine stack, so [`run`] never allocates.
//! Operations with one constant operand are fused (`AddC`, `MulC`, …), and
//! `if()` compiles to jumps so only the taken branch is evaluated.

use super::expr::{Bin, Expr, Un};

/// Capacity of the value stack of small programs.
pub(super) const SMALL: usize = 8;
/// Capacity of the value stack of large programs. Trees needing more fall
/// back to recursive evaluation of the tree.
pub(super) const STACK: usize = 32;

/// One instruction. "acc" is the top of the stack, "pop" removes the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Op {
    /// push acc; acc = c
    Const(f64),
    /// push acc; acc = t
    T,
    /// acc = pop + acc
    Add,
    /// acc = pop - acc
    Sub,
    /// acc = pop * acc
    Mul,
    /// acc = pop / acc
    Div,
    /// acc = acc + c
    AddC(f64),
    /// acc = acc * c
    MulC(f64),
    /// acc = acc / c
    DivC(f64),
    /// acc = c - acc
    RSubC(f64),
    /// acc = c / acc
    RDivC(f64),
    /// acc = acc * acc
    Square,
    /// acc = acc.powi(n)
    PowI(i32),
    /// acc = op(acc)
    Un(Un),
    /// acc = op(pop, acc)
    Bin(Bin),
    /// acc = op(acc, c)
    BinR(Bin, f64),
    /// acc = op(c, acc)
    BinL(Bin, f64),
    /// cond = acc; acc = pop; if cond == 0 jump
    Jz(usize),
    /// jump
    Jmp(usize),
}

impl Op {
    /// Whether the op only transforms acc (no load, pop or jump).
    fn is_transform(self) -> bool {
        matches!(
            self,
            Op::AddC(_)
                | Op::MulC(_)
                | Op::DivC(_)
                | Op::RSubC(_)
                | Op::RDivC(_)
                | Op::Square
                | Op::PowI(_)
                | Op::Un(_)
                | Op::BinR(..)
                | Op::BinL(..)
        )
    }
}

struct Compiler {
    ops: Vec<Op>,
    live: usize,
    max_live: usize,
}

impl Compiler {
    fn load(&mut self, op: Op) {
        self.ops.push(op);
        self.live += 1;
        self.max_live = self.max_live.max(self.live);
    }

    fn emit(&mut self, e: &Expr) {
        match e {
            Expr::Num(x) => self.load(Op::Const(*x)),
            Expr::T => self.load(Op::T),
            Expr::Un(op, a) => {
                self.emit(a);
                self.ops.push(Op::Un(*op));
            }
            Expr::Bin(op, a, b) => {
                if let Some(y) = b.as_num() {
                    self.emit(a);
                    self.ops.push(match op {
                        Bin::Add => Op::AddC(y),
                        Bin::Sub => Op::AddC(-y),
                        Bin::Mul => Op::MulC(y),
                        Bin::Div => Op::DivC(y),
                        Bin::Pow if y == 2.0 => Op::Square,
                        Bin::Pow if y == y.trunc() && y.abs() <= 64.0 => Op::PowI(y as i32),
                        _ => Op::BinR(*op, y),
                    });
                } else if let Some(x) = a.as_num() {
                    self.emit(b);
                    self.ops.push(match op {
                        Bin::Add => Op::AddC(x),
                        Bin::Sub => Op::RSubC(x),
                        Bin::Mul => Op::MulC(x),
                        Bin::Div => Op::RDivC(x),
                        _ => Op::BinL(*op, x),
                    });
                } else {
                    self.emit(a);
                    self.emit(b);
                    self.ops.push(match op {
                        Bin::Add => Op::Add,
                        Bin::Sub => Op::Sub,
                        Bin::Mul => Op::Mul,
                        Bin::Div => Op::Div,
                        _ => Op::Bin(*op),
                    });
                    self.live -= 1;
                }
            }
            Expr::If(c, a, b) => {
                self.emit(c);
                let jz = self.ops.len();
                self.ops.push(Op::Jz(0));
                self.live -= 1;
                self.emit(a);
                let jmp = self.ops.len();
                self.ops.push(Op::Jmp(0));
                self.live -= 1;
                self.ops[jz] = Op::Jz(self.ops.len());
                self.emit(b);
                self.ops[jmp] = Op::Jmp(self.ops.len());
            }
        }
    }
}

/// A compiled program.
#[derive(Clone, Debug)]
pub(super) enum Program {
    /// Only `t` is loaded, first: no stack needed (see [`run_chain`]).
    Chain(Box<[Op]>),
    /// Needs at most [`SMALL`] stack slots.
    Small(Box<[Op]>),
    /// Needs at most [`STACK`] stack slots.
    Large(Box<[Op]>),
}

/// Compiles `e`, or returns `None` when it needs more than [`STACK`] slots.
pub(super) fn compile(e: &Expr) -> Option<Program> {
    let mut c = Compiler {
        ops: Vec::new(),
        live: 0,
        max_live: 0,
    };
    c.emit(e);
    let ops = c.ops.into_boxed_slice();
    Some(match c.max_live {
        _ if ops.first() == Some(&Op::T) && ops.iter().skip(1).all(|op| op.is_transform()) => {
            Program::Chain(ops)
        }
        n if n <= SMALL => Program::Small(ops),
        n if n <= STACK => Program::Large(ops),
        _ => return None,
    })
}

impl Program {
    /// Runs the program at time `t`. Hot path: no allocation.
    #[inline]
    pub(super) fn run(&self, t: f64) -> f64 {
        match self {
            Program::Chain(ops) => run_chain(ops, t),
            Program::Small(ops) => run::<SMALL>(ops, t),
            Program::Large(ops) => run::<STACK>(ops, t),
        }
    }
}

/// Runs a program that loads `t` once, first, and then only transforms it
/// (no stack, no jumps): `cos(0.01*pi*t)`, `1 - u(t-50)`, …
#[inline]
fn run_chain(ops: &[Op], t: f64) -> f64 {
    let mut acc = t;
    for &op in ops.iter().skip(1) {
        acc = match op {
            Op::AddC(c) => acc + c,
            Op::MulC(c) => acc * c,
            Op::DivC(c) => acc / c,
            Op::RSubC(c) => c - acc,
            Op::RDivC(c) => c / acc,
            Op::Square => acc * acc,
            Op::PowI(n) => acc.powi(n),
            Op::Un(f) => f.apply(acc),
            Op::BinR(f, c) => f.apply(acc, c),
            Op::BinL(f, c) => f.apply(c, acc),
            // never emitted in a chain (they load or pop)
            _ => f64::NAN,
        };
    }
    acc
}

/// Runs a program needing at most `N` stack slots. Hot path: no allocation.
#[inline]
fn run<const N: usize>(ops: &[Op], t: f64) -> f64 {
    let mut stack = [0.0_f64; N];
    let mut sp = 0;
    let mut acc = 0.0;
    let mut pc = 0;
    while let Some(&op) = ops.get(pc) {
        pc += 1;
        match op {
            Op::Const(c) => {
                stack[sp] = acc;
                sp += 1;
                acc = c;
            }
            Op::T => {
                stack[sp] = acc;
                sp += 1;
                acc = t;
            }
            Op::Add => {
                sp -= 1;
                acc += stack[sp];
            }
            Op::Sub => {
                sp -= 1;
                acc = stack[sp] - acc;
            }
            Op::Mul => {
                sp -= 1;
                acc *= stack[sp];
            }
            Op::Div => {
                sp -= 1;
                acc = stack[sp] / acc;
            }
            Op::AddC(c) => acc += c,
            Op::MulC(c) => acc *= c,
            Op::DivC(c) => acc /= c,
            Op::RSubC(c) => acc = c - acc,
            Op::RDivC(c) => acc = c / acc,
            Op::Square => acc *= acc,
            Op::PowI(n) => acc = acc.powi(n),
            Op::Un(f) => acc = f.apply(acc),
            Op::Bin(f) => {
                sp -= 1;
                acc = f.apply(stack[sp], acc);
            }
            Op::BinR(f, c) => acc = f.apply(acc, c),
            Op::BinL(f, c) => acc = f.apply(c, acc),
            Op::Jz(target) => {
                let c = acc;
                sp -= 1;
                acc = stack[sp];
                if c == 0.0 {
                    pc = target;
                }
            }
            Op::Jmp(target) => pc = target,
        }
    }
    acc
}
