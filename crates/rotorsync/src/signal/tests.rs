//! Tests of parsing, evaluation, derivatives, errors and serde.

use std::f64::consts::{E, PI};

use super::Formula;

/// A formula and the Rust function it should equal.
type Case = (&'static str, fn(f64) -> f64);

fn f(src: &str) -> Formula {
    Formula::parse(src).unwrap_or_else(|e| panic!("{e}"))
}

fn ev(src: &str, t: f64) -> f64 {
    f(src).eval(t)
}

/// Asserts `a` and `b` agree to a relative/absolute tolerance of 1e-12.
fn close(a: f64, b: f64, what: &str) {
    let tol = 1e-12 * (1.0 + b.abs());
    assert!(
        (a - b).abs() <= tol || (a.is_nan() && b.is_nan()),
        "{what}: got {a}, want {b}"
    );
}

fn check(src: &str, t: f64, want: f64) {
    let got = ev(src, t);
    close(got, want, &format!("{src} at t = {t}"));
    // The recursive tree walk agrees with the bytecode.
    close(f(src).expr.eval(t), want, &format!("tree {src} at t = {t}"));
}

#[test]
fn numbers_constants_and_variable() {
    check("3.5", 0.0, 3.5);
    check(".5", 0.0, 0.5);
    check("2.", 0.0, 2.0);
    check("1e-3", 0.0, 1e-3);
    check("1.5E+2", 0.0, 150.0);
    check("pi", 0.0, PI);
    check("e", 0.0, E);
    check("t", 7.25, 7.25);
    check("  t\t", -1.0, -1.0);
    assert_eq!(f("3.5").as_constant(), Some(3.5));
    assert_eq!(f("2*pi").as_constant(), Some(2.0 * PI));
    assert_eq!(f("sin(pi/2) + 2^3").as_constant(), Some(9.0));
    assert_eq!(f("t - t").as_constant(), None);
    assert_eq!(f("0*t").as_constant(), Some(0.0));
    assert_eq!(Formula::constant(-2.5).eval(100.0), -2.5);
    assert_eq!(Formula::constant(-2.5).source(), "-2.5");
}

#[test]
fn operator_precedence() {
    check("1 + 2*3", 0.0, 7.0);
    check("(1 + 2)*3", 0.0, 9.0);
    check("10 - 4 - 3", 0.0, 3.0);
    check("16/4/2", 0.0, 2.0);
    check("2^3^2", 0.0, 512.0);
    check("(2^3)^2", 0.0, 64.0);
    check("-t^2", 3.0, -9.0);
    check("(-t)^2", 3.0, 9.0);
    check("2^-1", 0.0, 0.5);
    check("-2^-2", 0.0, -0.25);
    check("--t", 4.0, 4.0);
    check("+t", 4.0, 4.0);
    check("2*-t", 4.0, -8.0);
    check("-t*2 + 1", 4.0, -7.0);
    check("t - -1", 4.0, 5.0);
    check("1 + 2 < 4", 0.0, 1.0);
    check("t*2 >= 2 + 5", 3.0, 0.0);
    check("(1 < 2) + (3 < 2)", 0.0, 1.0);
    check("2*sin(t)^2", 0.7, 2.0 * 0.7f64.sin().powi(2));
    check("t^2*3", 2.0, 12.0);
    check("t^0.5", 2.0, 2f64.sqrt());
    check("t^3 - t^-2", 2.0, 8.0 - 0.25);
    check("t/t/t", 2.0, 0.5);
    check("1/(t*t)", 2.0, 0.25);
    check("2*(3*t)", 2.0, 12.0);
    check("3 - t", 2.0, 1.0);
    check("3 / t", 2.0, 1.5);
    // fused constant operations inside programs that need the stack
    check("t*(3 - t)", 2.0, 2.0);
    check("t + 3/t", 2.0, 3.5);
    check("t*(t/4) - t", 2.0, -1.0);
    check(
        "t + (t + 1)^3 + (t - 1)^2 + t^-1",
        2.0,
        2.0 + 27.0 + 1.0 + 0.5,
    );
    check("t*atan2(t, 2) + t*atan2(2, t)", 2.0, 4.0 * 1f64.atan());
    check("t*min(t, 1) + t*max(3, t)", 2.0, 2.0 + 6.0);
}

#[test]
fn comparisons() {
    for (op, want) in [
        ("<", [1.0, 0.0, 0.0]),
        ("<=", [1.0, 1.0, 0.0]),
        (">", [0.0, 0.0, 1.0]),
        (">=", [0.0, 1.0, 1.0]),
        ("==", [0.0, 1.0, 0.0]),
        ("!=", [1.0, 0.0, 1.0]),
    ] {
        for (t, w) in [1.0, 2.0, 3.0].into_iter().zip(want) {
            check(&format!("t {op} 2"), t, w);
            // constant on the left, and neither side constant
            check(&format!("(4 - t) {op} 2"), 4.0 - t, w);
            check(&format!("t {op} t - t + 2"), t, w);
        }
    }
}

#[test]
fn functions() {
    let x = 0.37;
    let cases: [Case; 18] = [
        ("sin", f64::sin),
        ("cos", f64::cos),
        ("tan", f64::tan),
        ("asin", f64::asin),
        ("acos", f64::acos),
        ("atan", f64::atan),
        ("sinh", f64::sinh),
        ("cosh", f64::cosh),
        ("tanh", f64::tanh),
        ("exp", f64::exp),
        ("ln", f64::ln),
        ("log", f64::ln),
        ("log10", f64::log10),
        ("sqrt", f64::sqrt),
        ("abs", f64::abs),
        ("floor", f64::floor),
        ("ceil", f64::ceil),
        ("ramp", |x| x.max(0.0)),
    ];
    for (name, g) in cases {
        for t in [x, -x, 2.5 * x] {
            check(&format!("{name}(t)"), t, g(t));
        }
        // folded at parse time to the same value
        assert_eq!(
            f(&format!("{name}({x})")).as_constant(),
            Some(g(x)),
            "{name}"
        );
    }
    check("abs(t)", -2.0, 2.0);
    check("floor(t)", -1.5, -2.0);
    check("ceil(t)", -1.5, -1.0);
    for (t, s) in [(-3.0, -1.0), (0.0, 0.0), (0.1, 1.0)] {
        check("sign(t)", t, s);
    }
    for name in ["u", "step", "heaviside"] {
        check(&format!("{name}(t)"), -0.001, 0.0);
        check(&format!("{name}(t)"), 0.0, 1.0);
        check(&format!("{name}(t)"), 5.0, 1.0);
    }
    check("ramp(t)", -1.0, 0.0);
    check("ramp(t)", 2.0, 2.0);
    check("atan2(t, -1)", 1.0, 1f64.atan2(-1.0));
    check("atan2(-1, t)", 1.0, (-1f64).atan2(1.0));
    check("atan2(t, t - 3)", 1.0, 1f64.atan2(-2.0));
    check("min(t, 2)", 1.0, 1.0);
    check("min(t, 2)", 3.0, 2.0);
    check("max(t, 2)", 1.0, 2.0);
    check("max(2, t)", 3.0, 3.0);
    check("pow(t, 3)", 2.0, 8.0);
    check("pow(2, t)", 3.0, 8.0);
    check("pow(t, t)", 3.0, 27.0);
    for (t, lo1, lo0) in [
        (-1.0, 1.0, 0.0),
        (0.0, 1.0, 0.0),
        (1.0, 2.0, 2.0),
        (5.0, 3.0, 3.0),
    ] {
        check("clamp(t*2, 1, 3)", t, lo1);
        check("clamp(t*2, 0, 3)", t, lo0);
    }
    for (t, want) in [(-0.5, 0.0), (0.0, 1.0), (1.9, 1.0), (2.0, 0.0), (3.0, 0.0)] {
        check("pulse(t, 2)", t, want);
        check("pulse(t - 10, t - t + 2)", t + 10.0, want);
    }
    check("pulse(t, -1)", -0.5, 0.0);
}

#[test]
fn conditionals() {
    let g = "if(t >= 25, cos(0.01*pi*t), 1)";
    check(g, 10.0, 1.0);
    check(g, 25.0, (0.25 * PI).cos());
    check(g, 40.0, (0.4 * PI).cos());
    check("if(t, 1, 2)", 0.0, 2.0);
    check("if(t, 1, 2)", -3.0, 1.0);
    check("if(t < 1, if(t < 0, -1, 0), 1)", -5.0, -1.0);
    check("if(t < 1, if(t < 0, -1, 0), 1)", 0.5, 0.0);
    check("if(t < 1, if(t < 0, -1, 0), 1)", 5.0, 1.0);
    // NaN counts as true; the other branch (sqrt of a negative) is not taken
    check("if(0/0, t, sqrt(-1))", 2.0, 2.0);
    check("if(t > 0, sqrt(t), 0)", -4.0, 0.0);
    // folded when the condition is constant or the branches agree
    assert_eq!(f("if(1 < 2, t, 5)"), f("t"));
    assert_eq!(f("if(t < 2, 3, 3)").as_constant(), Some(3.0));
    // jumps inside a larger expression keep the stack balanced
    check("1 + 2*if(t > 1, t, -t) - t", 3.0, 1.0 + 6.0 - 3.0);
    check("1 + 2*if(t > 1, t, -t) - t", -3.0, 1.0 + 6.0 + 3.0);
}

#[test]
fn scenario_examples() {
    let cases: [Case; 9] = [
        ("cos(0.01*pi*t)", |t| (0.01 * PI * t).cos()),
        ("0.2*t", |t| 0.2 * t),
        ("u(t-25) + u(t-50)", |t| {
            f64::from(u8::from(t >= 25.0)) + f64::from(u8::from(t >= 50.0))
        }),
        ("-u(t-50)", |t| if t >= 50.0 { -1.0 } else { 0.0 }),
        ("0.01*ramp(t-10)", |t| 0.01 * (t - 10.0).max(0.0)),
        ("1 - u(t-50)", |t| if t >= 50.0 { 0.0 } else { 1.0 }),
        ("if(t >= 25, cos(0.01*pi*t), 1)", |t| {
            if t >= 25.0 {
                (0.01 * PI * t).cos()
            } else {
                1.0
            }
        }),
        ("3.5", |_| 3.5),
        ("2*sin(t)^2 + exp(-t/3)", |t| {
            2.0 * t.sin().powi(2) + (-t / 3.0).exp()
        }),
    ];
    for (src, g) in cases {
        for t in [
            0.0, 5.0, 10.0, 12.5, 24.999, 25.0, 30.0, 49.9, 50.0, 75.0, 100.0,
        ] {
            check(src, t, g(t));
        }
    }
    assert_eq!(ev("u(t-25) + u(t-50)", 30.0), 1.0);
    assert_eq!(ev("u(t-25) + u(t-50)", 60.0), 2.0);
}

/// Central finite difference.
fn fd(g: &Formula, t: f64) -> f64 {
    let h = 1e-5 * (1.0 + t.abs());
    (g.eval(t + h) - g.eval(t - h)) / (2.0 * h)
}

#[test]
fn derivative_matches_finite_difference() {
    let smooth = [
        "cos(0.01*pi*t)",
        "0.2*t",
        "2*sin(t)^2 + exp(-t/3)",
        "t^3 - 2*t^2 + t - 7",
        "t^-2 + 1/t",
        "sqrt(t) + t^0.5*ln(t)",
        "log10(t) + log(2*t)",
        "tan(t/4)",
        "asin(t/10) + acos(t/11) + atan(t)",
        "sinh(t/3) - cosh(t/4) + tanh(t - 2)",
        "exp(sin(t))*cos(t^2)",
        "2^t + t^t + pow(t, 1.5)",
        "atan2(sin(t), 1 + t) + atan2(2, t)",
        "(t^2 + 1)/(t + 3)",
        "abs(t - 2.5)*t",
        "0.01*ramp(t-10) + ramp(t - 1)",
        "min(t, 3) + max(t^2, 2*t)",
        "clamp(t, 1, 2.5)",
        "if(t >= 2, t^2, -t) + u(t - 1)*t",
        "sign(t - 3)*t + floor(t) + pulse(t, 1)",
        "-t^2/(1 + e^t)",
    ];
    let points = [0.3, 0.7, 1.3, 1.7, 2.2, 3.4, 4.6];
    for src in smooth {
        let g = f(src);
        let d = g.derivative();
        // the rendering parses back to the same formula
        assert_eq!(f(d.source()), d, "{src} -> {}", d.source());
        for t in points {
            let want = fd(&g, t);
            let got = d.eval(t);
            assert!(
                (got - want).abs() <= 1e-6 * (1.0 + want.abs()),
                "d/dt {src} at t = {t}: symbolic {got} ({}), numeric {want}",
                d.source()
            );
        }
    }
}

#[test]
fn derivative_simplifies() {
    let d = |s: &str| f(s).derivative();
    assert_eq!(d("3.5").as_constant(), Some(0.0));
    assert_eq!(d("0.2*t").as_constant(), Some(0.2));
    assert_eq!(d("u(t-25) + u(t-50)").as_constant(), Some(0.0));
    assert_eq!(d("-u(t-50)").as_constant(), Some(0.0));
    assert_eq!(d("1 - u(t-50)").as_constant(), Some(0.0));
    assert_eq!(
        d("sign(t) + floor(t) + (t > 2) + pulse(t, 3)").as_constant(),
        Some(0.0)
    );
    assert_eq!(d("0.01*ramp(t-10)"), f("0.01*u(t - 10)"));
    assert_eq!(d("abs(t)"), f("sign(t)"));
    assert_eq!(d("t^2"), f("2*t"));
    assert_eq!(d("-t"), f("-1"));
    assert_eq!(d("cos(2*t)"), f("-2*sin(2*t)"));
    assert_eq!(d("max(t, 1)"), f("if(t >= 1, 1, 0)"));
    assert_eq!(d("min(t, 2*t)"), f("if(t <= 2*t, 1, 2)"));
    let g = d("if(t >= 25, cos(0.01*pi*t), 1)");
    assert_eq!(g.eval(10.0), 0.0);
    close(
        g.eval(30.0),
        -0.01 * PI * (0.3 * PI).sin(),
        "derivative of the if() example",
    );
    // constant factors move to the front and merge
    assert_eq!(f("(2*t)*(3*sin(t))"), f("6*(t*sin(t))"));
    assert_eq!(f("t*2 - 3*t"), f("2*t - 3*t"));
    // second derivative
    assert_eq!(d("t^3").derivative(), f("6*t"));
}

#[test]
fn rendering_round_trips() {
    for src in [
        "-t^2",
        "(-t)^2",
        "2^3^t",
        "(2^t)^3",
        "t - (t - 1)",
        "t/(t/2)",
        "-(t*t)",
        "t^-t",
        "t^(t*2)",
        "(t < 1) == (t > 2)",
        "(t < 1) + 1",
        "1e-7*t + 1e300*t + 123456789012345680000*t",
        "if(t, min(t, 1), atan2(t, pulse(t, 2)))",
        "clamp(t, -1, 1)",
        "(-2)^t",
        "-t - -t",
    ] {
        let g = f(src);
        let rendered = g.expr.to_string();
        let back = f(&rendered);
        assert_eq!(back, g, "{src} rendered as {rendered}");
        for t in [0.5, 1.5, 3.0] {
            close(back.eval(t), g.eval(t), &rendered);
        }
    }
    assert_eq!(Formula::constant(f64::INFINITY).source(), "(1/0)");
    assert!(f(Formula::constant(f64::NAN).source()).eval(0.0).is_nan());
    assert_eq!(f("2*t - 25").derivative().source(), "2");
    assert_eq!(f("u(t-25)").expr.to_string(), "u(t - 25)");
}

fn err(src: &str) -> super::FormulaError {
    match Formula::parse(src) {
        Ok(g) => panic!("{src:?} parsed as {g:?}"),
        Err(e) => e,
    }
}

#[test]
fn errors_name_the_column() {
    let e = err("cos(0.01*pi*");
    assert_eq!(
        e.to_string(),
        "in formula \"cos(0.01*pi*\" at column 13: expected an expression, found end of input"
    );
    assert_eq!(e.formula, "cos(0.01*pi*");
    let cases = [
        ("", 1, "expected an expression, found end of input"),
        ("   ", 4, "expected an expression, found end of input"),
        ("foo(t)", 1, "unknown function \"foo\""),
        ("2*x", 3, "unknown identifier \"x\""),
        ("sin(t, 2)", 1, "function \"sin\" takes 1 argument, found 2"),
        (
            "atan2(t)",
            1,
            "function \"atan2\" takes 2 arguments, found 1",
        ),
        ("1 + if()", 5, "function \"if\" takes 3 arguments, found 0"),
        (
            "t t",
            3,
            "expected an operator or end of input, found \"t\"",
        ),
        ("2t", 2, "implicit multiplication"),
        ("t)", 2, "unmatched \")\""),
        ("(t + 1", 7, "expected \")\" to close the \"(\" at column 1"),
        ("min(1, 2", 9, "expected \",\" or \")\""),
        ("max(1,)", 7, "expected an expression, found \")\""),
        ("t $ 2", 3, "unexpected character '$'"),
        ("t = 2", 3, "use \"==\""),
        ("2**t", 2, "use \"^\""),
        ("1 < t < 2", 7, "cannot be chained"),
        ("sin + 1", 1, "needs its arguments in parentheses"),
        ("pi(2)", 1, "\"pi\" is not a function"),
        ("1e+", 1, "invalid number \"1e+\""),
        (". + 1", 1, "expected digits"),
        ("1.2.3", 4, "expected an operator"),
        ("*t", 1, "expected an expression, found \"*\""),
        ("é + t", 1, "unexpected character 'é'"),
        ("t + é", 5, "unexpected character 'é'"),
    ];
    for (src, column, needle) in cases {
        let e = err(src);
        assert_eq!(e.column, column, "{src:?}: {e}");
        assert!(e.message.contains(needle), "{src:?}: {e}");
        let text = e.to_string();
        assert!(!text.contains('\n'), "{text}");
        assert!(text.contains(&format!("at column {column}")), "{text}");
    }
}

#[test]
fn pathological_inputs_are_errors_not_crashes() {
    let deep = format!("{}t{}", "(".repeat(5000), ")".repeat(5000));
    assert!(err(&deep).message.contains("too deeply nested"));
    let minus = format!("{}t", "-".repeat(5000));
    assert!(err(&minus).message.contains("too deeply nested"));
    let long_sum = vec!["t"; 5000].join("+");
    assert!(err(&long_sum).message.contains("too deeply nested"));
    // moderately large formulas still work, through the tree if need be
    let sum = vec!["t"; 200].join("+");
    assert_eq!(ev(&sum, 0.5), 100.0);
    let nested = format!("{}t{}", "(t + ".repeat(60), ")".repeat(60));
    assert_eq!(ev(&nested, 1.0), 61.0);
    assert!(matches!(f(&nested).code, super::Code::Tree));
    assert_eq!(f(&nested).derivative().as_constant(), Some(61.0));
}

#[test]
fn formula_is_send_sync_clone() {
    fn assert_send_sync<T: Send + Sync + Clone>() {}
    assert_send_sync::<Formula>();
    let g = f("t^2");
    let h = g.clone();
    assert_eq!(h.eval(3.0), 9.0);
    assert_eq!(g.to_string(), "t^2");
    assert_eq!("t^2".parse::<Formula>().ok(), Some(g));
}

#[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Holder {
    x: Formula,
}

#[test]
fn serde_toml_round_trip() {
    let h: Holder = toml::from_str("x = \"cos(t)\"").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(h.x.source(), "cos(t)");
    assert_eq!(h.x.eval(1.0), 1f64.cos());
    let text = toml::to_string(&h).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(text.trim(), "x = \"cos(t)\"");
    let back: Holder = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back, h);

    let h: Holder = toml::from_str("x = 2").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(h.x.as_constant(), Some(2.0));
    let text = toml::to_string(&h).unwrap_or_else(|e| panic!("{e}"));
    let back: Holder = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back.x.as_constant(), Some(2.0));
    assert!(
        !text.contains('"'),
        "a constant is written as a number: {text}"
    );

    let h: Holder = toml::from_str("x = -0.25").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(h.x.eval(9.0), -0.25);
    let h: Holder = toml::from_str("x = \"3.5\"").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(h.x.as_constant(), Some(3.5));

    // a derivative serializes to text that parses back
    let d = Holder {
        x: f("2*sin(t)^2 + exp(-t/3)").derivative(),
    };
    let text = toml::to_string(&d).unwrap_or_else(|e| panic!("{e}"));
    let back: Holder = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back, d);

    let e = toml::from_str::<Holder>("x = \"cos(0.01*pi*\"")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("cos(0.01*pi*") && e.contains("column 13"), "{e}");
    let e = toml::from_str::<Holder>("x = true")
        .err()
        .map(|e| e.to_string());
    assert!(e.is_some_and(|e| e.contains("a number or a formula")));
}

/// Nodes of an expression tree.
fn nodes(e: &super::expr::Expr) -> f64 {
    use super::expr::Expr;
    match e {
        Expr::Num(_) | Expr::T => 1.0,
        Expr::Un(_, a) => 1.0 + nodes(a),
        Expr::Bin(_, a, b) => 1.0 + nodes(a) + nodes(b),
        Expr::If(c, a, b) => 1.0 + nodes(c) + nodes(a) + nodes(b),
    }
}

#[test]
fn derivative_bound_holds_and_long_products_are_refused() {
    let product = vec!["sin(t)"; 60].join("*");
    for src in [
        "t",
        "3",
        "cos(0.05*t) - 1",
        "if(t >= 25, cos(0.01*pi*t), 1)",
        "t^t^t",
        "min(t*t, sin(t)) / max(exp(t), 2) + atan2(t, 1 + t)",
        "sqrt(1 + t^2) * ln(2 + t) * tan(t) * acos(t/10) * pulse(t - 1, 2)",
        "sign(t)*abs(t)*ramp(t-1)*u(t)*floor(t)*ceil(t)*log10(1+t)*asin(t/9)*atan(t)",
        "sinh(t)/cosh(t) - tanh(t)^2",
        product.as_str(),
    ] {
        let f = Formula::parse(src).unwrap();
        let (size, bound) = f.expr.derivative_bound();
        assert_eq!(size, nodes(&f.expr), "{src}");
        let d = f.expr.derivative();
        assert!(nodes(&d) <= bound, "{src}: {} > {bound}", nodes(&d));
        assert_eq!(f.checked_derivative().unwrap(), f.derivative(), "{src}");
    }
    // A product of 250 factors: a derivative of O(250²) nodes, refused.
    let long = vec!["sin(t)"; 250].join("*");
    let e = Formula::parse(&long)
        .unwrap()
        .checked_derivative()
        .unwrap_err();
    assert!(e.to_string().contains("its time derivative"), "{e}");
    assert!(e.to_string().len() < 300, "{e}");
}
