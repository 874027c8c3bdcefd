//! Budgets checked when a scenario or a tuning file is loaded, before
//! anything is allocated or run: what a file may ask of the machine.
//!
//! Each [`Limit`] has a documented default (see `docs/scenario.md`,
//! "Limits", and `docs/tuning.md`), and can be raised (or lowered) by the
//! caller: the CLI's `--limit NAME=VALUE`. A refusal is one line saying what
//! the file asked for, the limit, and which key to change
//! ([`Limits::check`]).
//!
//! Besides these budgets, loading is linear in the size of the input (ids,
//! edges, generators and formulas are checked with hash maps and bounded
//! recursion), and messages quote long text and huge numbers shortened
//! ([`num`], [`excerpt`]).

use std::fmt;

/// One budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Limit {
    /// Bytes of one input file (scenario, tuning file, CSV layout); the
    /// front end checks it before reading.
    InputBytes,
    /// Agents of a scenario.
    Agents,
    /// Edges of all the graphs of a scenario (written, generated, from an
    /// adjacency matrix; every graph of the schedule counted).
    Edges,
    /// Integration steps of a run (`t_final / dt`).
    Steps,
    /// Agents × steps of a run: the work of one simulation.
    AgentSteps,
    /// Values of a trace: rows × columns.
    TraceValues,
    /// Agent pairs of the pair metrics (`[metrics] pairs`).
    Pairs,
    /// Candidates per generation of a tuning run.
    Population,
    /// Generations of a tuning run.
    Generations,
    /// Evaluations of a tuning run (population × generations).
    Evaluations,
    /// Agent-steps of a whole tuning run (evaluations × agent-steps of the
    /// costliest candidate the parameter bounds allow).
    TuneAgentSteps,
}

impl Limit {
    /// Every limit, in the order of the docs.
    pub const ALL: [Limit; 11] = [
        Limit::InputBytes,
        Limit::Agents,
        Limit::Edges,
        Limit::Steps,
        Limit::AgentSteps,
        Limit::TraceValues,
        Limit::Pairs,
        Limit::Population,
        Limit::Generations,
        Limit::Evaluations,
        Limit::TuneAgentSteps,
    ];

    /// The name used by `--limit NAME=VALUE` and in messages.
    pub fn name(self) -> &'static str {
        match self {
            Limit::InputBytes => "input_bytes",
            Limit::Agents => "agents",
            Limit::Edges => "edges",
            Limit::Steps => "steps",
            Limit::AgentSteps => "agent_steps",
            Limit::TraceValues => "trace_values",
            Limit::Pairs => "pairs",
            Limit::Population => "population",
            Limit::Generations => "generations",
            Limit::Evaluations => "evaluations",
            Limit::TuneAgentSteps => "tune_agent_steps",
        }
    }

    /// The default value.
    pub fn default_value(self) -> u64 {
        match self {
            // 16 MiB: a 10 000-agent file of [[agents]] tables is about 1 MB.
            Limit::InputBytes => 16 << 20,
            Limit::Agents => 1_000_000,
            Limit::Edges => 20_000_000,
            // 10⁹ steps: 11.6 days of flight at dt = 1 ms.
            Limit::Steps => 1_000_000_000,
            // About 10⁴ s of two cores at 10⁷ agent-steps/s.
            Limit::AgentSteps => 100_000_000_000,
            // About 20 GB of CSV.
            Limit::TraceValues => 1_000_000_000,
            Limit::Pairs => 1_000_000,
            Limit::Population => 1_000_000,
            Limit::Generations => 1_000_000,
            Limit::Evaluations => 10_000_000,
            Limit::TuneAgentSteps => 1_000_000_000_000,
        }
    }

    /// The limit of this name.
    pub fn from_name(name: &str) -> Option<Limit> {
        Limit::ALL.into_iter().find(|l| l.name() == name)
    }

    /// The unit of the counted quantity, for messages.
    fn unit(self) -> &'static str {
        match self {
            Limit::InputBytes => "bytes",
            Limit::Agents => "agents",
            Limit::Edges => "edges",
            Limit::Steps => "steps",
            Limit::AgentSteps | Limit::TuneAgentSteps => "agent-steps",
            Limit::TraceValues => "trace values",
            Limit::Pairs => "pairs",
            Limit::Population => "candidates per generation",
            Limit::Generations => "generations",
            Limit::Evaluations => "evaluations",
        }
    }
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The budgets in force; `Default` is every [`Limit::default_value`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits([u64; Limit::ALL.len()]);

impl Default for Limits {
    fn default() -> Self {
        Limits(Limit::ALL.map(Limit::default_value))
    }
}

impl Limits {
    /// The value of `limit`.
    pub fn get(&self, limit: Limit) -> u64 {
        self.0[limit as usize]
    }

    /// Sets `limit` to `value`.
    pub fn set(&mut self, limit: Limit, value: u64) {
        self.0[limit as usize] = value;
    }

    /// Applies `NAME=VALUE` (the value an integer, or a number such as
    /// `1e12` that is one).
    ///
    /// # Errors
    /// An unknown name or a value that is not a non-negative whole number.
    pub fn apply(&mut self, assignment: &str) -> Result<(), String> {
        let names = || {
            Limit::ALL
                .iter()
                .map(|l| l.name())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let Some((name, value)) = assignment.split_once('=') else {
            return Err(format!(
                "`{}` is not NAME=VALUE (names: {})",
                excerpt(assignment, 40),
                names()
            ));
        };
        let limit = Limit::from_name(name.trim()).ok_or_else(|| {
            format!(
                "unknown limit `{}` (names: {})",
                excerpt(name.trim(), 40),
                names()
            )
        })?;
        let value = value.trim();
        let v = value.parse::<u64>().ok().or_else(|| {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0 && v.fract() == 0.0 && *v < 1.8e19)
                .map(|v| v as u64)
        });
        match v {
            Some(v) => {
                self.set(limit, v);
                Ok(())
            }
            None => Err(format!(
                "{limit} = `{}` is not a non-negative whole number",
                excerpt(value, 40)
            )),
        }
    }

    /// Checks that `asked` (a count computed in floating point, so that a
    /// huge request cannot overflow) fits `limit`.
    ///
    /// # Errors
    /// One line: `what` asks for N units, over the limit, and `change` (the
    /// key to change), then how to raise the limit.
    pub fn check(&self, limit: Limit, asked: f64, what: &str, change: &str) -> Result<(), String> {
        let max = self.get(limit);
        if asked.is_finite() && asked <= max as f64 {
            return Ok(());
        }
        let asked = if asked.is_finite() {
            num(asked.round())
        } else {
            "more than 1e308".to_string()
        };
        Err(format!(
            "{what} asks for {asked} {}, over the limit of {} (change {change}, or raise the limit with --limit {limit}=N)",
            limit.unit(),
            num(max as f64),
        ))
    }
}

/// A number for a message: as Rust prints it, except that huge and tiny
/// magnitudes are written in exponent form (`1e308`, not 309 digits).
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && v != 0.0 && !(1e-6..1e15).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `s` as is up to `max` characters; longer, its start, an ellipsis and its
/// length.
pub fn excerpt(s: &str, max: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        return s.to_string();
    }
    let head: String = s.chars().take(max).collect();
    format!("{head}… ({n} characters)")
}

/// The part of `s` around character `column` (1-based), at most about
/// `max` characters, with ellipses where it is cut; `s` itself when short.
pub fn excerpt_at(s: &str, column: usize, max: usize) -> String {
    let n = s.chars().count();
    if n <= max {
        return s.to_string();
    }
    let half = max / 2;
    let start = column.saturating_sub(1).saturating_sub(half).min(n - max);
    let body: String = s.chars().skip(start).take(max).collect();
    format!(
        "{}{body}{}",
        if start > 0 { "…" } else { "" },
        if start + max < n { "…" } else { "" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_defaults() {
        for l in Limit::ALL {
            assert_eq!(Limit::from_name(l.name()), Some(l));
            assert_eq!(Limits::default().get(l), l.default_value());
        }
    }

    #[test]
    fn assignments() {
        let mut l = Limits::default();
        l.apply("steps=1e12").unwrap();
        assert_eq!(l.get(Limit::Steps), 1_000_000_000_000);
        l.apply("agents = 7").unwrap();
        assert_eq!(l.get(Limit::Agents), 7);
        assert!(l.apply("steps").unwrap_err().contains("NAME=VALUE"));
        assert!(
            l.apply("nope=1")
                .unwrap_err()
                .contains("unknown limit `nope`")
        );
        assert!(l.apply("steps=-1").unwrap_err().contains("whole number"));
        assert!(l.apply("steps=1.5").unwrap_err().contains("whole number"));
        assert!(l.apply("steps=nan").unwrap_err().contains("whole number"));
    }

    #[test]
    fn check_says_what_the_limit_and_the_key() {
        let l = Limits::default();
        assert!(l.check(Limit::Steps, 1e9, "x", "y").is_ok());
        let e = l
            .check(Limit::Steps, f64::MAX, "t_final / dt", "sim.t_final")
            .unwrap_err();
        assert_eq!(
            e,
            "t_final / dt asks for 1.7976931348623157e308 steps, over the limit of 1000000000 (change sim.t_final, or raise the limit with --limit steps=N)"
        );
        assert!(l.check(Limit::Steps, f64::INFINITY, "x", "y").is_err());
        assert!(l.check(Limit::Steps, f64::NAN, "x", "y").is_err());
    }

    #[test]
    fn short_numbers_and_excerpts() {
        assert_eq!(num(1e308), "1e308");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(1e-300), "1e-300");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(12345.0), "12345");
        assert_eq!(excerpt("abc", 5), "abc");
        assert_eq!(excerpt("abcdef", 3), "abc… (6 characters)");
        let long = "x".repeat(100) + "Y" + &"z".repeat(100);
        let e = excerpt_at(&long, 101, 20);
        assert!(
            e.contains('Y') && e.starts_with('…') && e.ends_with('…'),
            "{e}"
        );
        assert!(e.chars().count() <= 22);
    }
}
