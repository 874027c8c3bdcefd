//! Simulations stepped in alternating blocks, for rate ratios on a noisy
//! machine: the speed of a shared virtual machine changes from one second
//! to the next by as much as 2×, so the rates of two runs made one after
//! the other compare the machine's moods as much as the code. Here the
//! simulations (two or more) are loaded first, then stepped block by block
//! in turn (`ka` steps of A, `kb` of B, …, `rounds` times, after one block
//! each to warm up); each round's ratio of B's rate (and C's, …) to A's
//! compares them under the same conditions, and their median is the figure
//! to quote.
//!
//! ```text
//! cargo run --release -p rotorsync --example interleaved -- \
//!     A.toml THREADS_A STEPS_A  B.toml THREADS_B STEPS_B  [C.toml …]  ROUNDS
//! ```
//!
//! Prints each side's best and median agent-steps/s and the median and
//! quartiles of the per-round ratios B/A (C/A, …). `scripts/scale-ratios.sh` runs it
//! on the benchmark swarm at the sizes of `docs/performance.md`.
//!
//! THREADS `2x1` loads two independent copies of the file, each on one
//! thread, and steps them at the same time on two threads of their own that
//! share nothing: their summed rate against one copy's (`1`) is the most
//! that two cores of this machine give this work, the ceiling that
//! `--threads 2` is measured against.

use rotorsync::{Scenario, Simulation};
use std::process::ExitCode;
use std::time::Instant;

/// One side: a simulation, or two independent one-thread copies stepped at
/// the same time (`2x1`).
enum Side {
    One(Box<Simulation>),
    Twin(Box<[Simulation; 2]>),
}

fn load_one(path: &str, threads: usize) -> Result<Simulation, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let sc = Scenario::from_toml_str(&text, "interleaved").map_err(|e| format!("{path}: {e}"))?;
    let mut sim = Simulation::new(sc).map_err(|e| format!("{path}: {e}"))?;
    sim.set_threads(threads)
        .map_err(|e| format!("{path}: {e}"))?;
    Ok(sim)
}

fn load(path: &str, threads: &str) -> Result<Side, String> {
    if threads == "2x1" {
        return Ok(Side::Twin(Box::new([
            load_one(path, 1)?,
            load_one(path, 1)?,
        ])));
    }
    let threads: usize = threads
        .parse()
        .map_err(|_| format!("threads `{threads}`: neither a whole number nor `2x1`"))?;
    Ok(Side::One(Box::new(load_one(path, threads)?)))
}

impl Side {
    fn len(&self) -> usize {
        match self {
            Side::One(s) => s.len(),
            Side::Twin(t) => t[0].len(),
        }
    }

    fn threads(&self) -> String {
        match self {
            Side::One(s) => s.threads().to_string(),
            Side::Twin(_) => "2 × 1 (independent copies)".to_string(),
        }
    }
}

/// `k` steps of one simulation (an error if the run ends first).
fn steps(sim: &mut Simulation, k: usize, what: &str) -> Result<(), String> {
    for _ in 0..k {
        if !sim.step() {
            return Err(format!(
                "{what} ended at t = {} s ({}): give it a longer t_final",
                sim.time(),
                sim.failure()
                    .map_or("t_final".to_string(), |f| f.to_string())
            ));
        }
    }
    Ok(())
}

/// Agent-steps per second of `k` steps of the side (both copies' summed).
/// A simulation on several threads first takes one step off the clock: its
/// crew has parked while the other sides ran, and a run that steps without
/// pause never waits for it to wake.
fn block(side: &mut Side, k: usize, what: &str) -> Result<f64, String> {
    if let Side::One(sim) = side
        && sim.threads() > 1
    {
        steps(sim, 1, what)?;
    }
    let t0 = Instant::now();
    let agent_steps = match side {
        Side::One(sim) => {
            steps(sim, k, what)?;
            sim.len() * k
        }
        Side::Twin(twin) => {
            let [s0, s1] = &mut **twin;
            std::thread::scope(|scope| {
                let other = scope.spawn(|| steps(s1, k, what));
                let mine = steps(s0, k, what);
                mine.and(other.join().expect("a stepping thread panicked"))
            })?;
            2 * s0.len() * k
        }
    };
    Ok(agent_steps as f64 / t0.elapsed().as_secs_f64())
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn run(args: &[String]) -> Result<(), String> {
    const USAGE: &str = "usage: interleaved A.toml THREADS STEPS B.toml THREADS STEPS [C.toml THREADS STEPS ...] ROUNDS";
    let Some((rounds, sides)) = args.split_last() else {
        return Err(USAGE.into());
    };
    if sides.len() < 6 || !sides.len().is_multiple_of(3) {
        return Err(USAGE.into());
    }
    let num = |s: &str, what: &str| -> Result<usize, String> {
        s.parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("{what} `{s}`: not a positive whole number"))
    };
    let rounds = num(rounds, "rounds")?;
    // Per side: the simulation, its steps per block, its file, its rates.
    let mut runs = Vec::new();
    for side in sides.chunks(3) {
        let (file, threads, k) = (&side[0], &side[1], num(&side[2], "steps")?);
        let mut sim = load(file, threads)?;
        block(&mut sim, k, file)?; // warm-up
        runs.push((sim, k, file.as_str(), Vec::with_capacity(rounds)));
    }
    for _ in 0..rounds {
        for (sim, k, file, rates) in &mut runs {
            rates.push(block(sim, *k, file)?);
        }
    }
    // Each later side's rate over A's, round by round.
    let mut ratios: Vec<Vec<f64>> = runs[1..]
        .iter()
        .map(|r| r.3.iter().zip(&runs[0].3).map(|(y, x)| y / x).collect())
        .collect();
    let names = ["A", "B", "C", "D", "E", "F", "G", "H"];
    let name = |i: usize| {
        names
            .get(i)
            .map_or_else(|| format!("#{}", i + 1), |s| s.to_string())
    };
    for (i, (sim, _, _, rates)) in runs.iter_mut().enumerate() {
        println!(
            "{}: {} agents, {} threads: best {:.3} M, median {:.3} M agent-steps/s",
            name(i),
            sim.len(),
            sim.threads(),
            quantile(rates, 1.0) / 1e6,
            quantile(rates, 0.5) / 1e6
        );
    }
    for (i, q) in ratios.iter_mut().enumerate() {
        println!(
            "{}/A per round ({rounds} rounds): median {:.3}, quartiles {:.3}–{:.3}",
            name(i + 1),
            quantile(q, 0.5),
            quantile(q, 0.25),
            quantile(q, 0.75)
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
