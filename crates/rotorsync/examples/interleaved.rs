//! Two simulations stepped in alternating blocks, for rate ratios on a
//! noisy machine: the speed of a shared virtual machine changes from one
//! second to the next by as much as 2×, so the rates of two runs made one
//! after the other compare the machine's moods as much as the code. Here
//! both simulations are loaded first, then stepped block by block in turn
//! (`ka` steps of A, `kb` of B, `rounds` times, after one block each to
//! warm up); each round's ratio of B's rate to A's compares the two under
//! the same conditions, and their median is the figure to quote.
//!
//! ```text
//! cargo run --release -p rotorsync --example interleaved -- \
//!     A.toml THREADS_A STEPS_A  B.toml THREADS_B STEPS_B  ROUNDS
//! ```
//!
//! Prints each side's best and median agent-steps/s and the median and
//! quartiles of the per-round ratios B/A. `scripts/scale-ratios.sh` runs it
//! on the benchmark swarm at the sizes of `docs/performance.md`.

use rotorsync::{Scenario, Simulation};
use std::process::ExitCode;
use std::time::Instant;

fn load(path: &str, threads: &str) -> Result<Simulation, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let sc = Scenario::from_toml_str(&text, "interleaved").map_err(|e| format!("{path}: {e}"))?;
    let threads: usize = threads
        .parse()
        .map_err(|_| format!("threads `{threads}`: not a whole number"))?;
    let mut sim = Simulation::new(sc).map_err(|e| format!("{path}: {e}"))?;
    sim.set_threads(threads)
        .map_err(|e| format!("{path}: {e}"))?;
    Ok(sim)
}

/// Agent-steps per second of `k` steps (an error if the run ends first).
fn block(sim: &mut Simulation, k: usize, what: &str) -> Result<f64, String> {
    let t0 = Instant::now();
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
    Ok((sim.len() * k) as f64 / t0.elapsed().as_secs_f64())
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn run(args: &[String]) -> Result<(), String> {
    let [a, ta, ka, b, tb, kb, rounds] = args else {
        return Err("usage: interleaved A.toml THREADS STEPS B.toml THREADS STEPS ROUNDS".into());
    };
    let num = |s: &str, what: &str| -> Result<usize, String> {
        s.parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("{what} `{s}`: not a positive whole number"))
    };
    let (ka, kb, rounds) = (num(ka, "steps")?, num(kb, "steps")?, num(rounds, "rounds")?);
    let (mut sa, mut sb) = (load(a, ta)?, load(b, tb)?);
    block(&mut sa, ka, a)?;
    block(&mut sb, kb, b)?;
    let (mut ra, mut rb, mut q) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..rounds {
        let x = block(&mut sa, ka, a)?;
        let y = block(&mut sb, kb, b)?;
        ra.push(x);
        rb.push(y);
        q.push(y / x);
    }
    let m = |v: &mut Vec<f64>| (quantile(v, 1.0) / 1e6, quantile(v, 0.5) / 1e6);
    let ((ba, ma), (bb, mb)) = (m(&mut ra), m(&mut rb));
    println!(
        "A: {} agents, {} threads: best {ba:.3} M, median {ma:.3} M agent-steps/s",
        sa.len(),
        sa.threads()
    );
    println!(
        "B: {} agents, {} threads: best {bb:.3} M, median {mb:.3} M agent-steps/s",
        sb.len(),
        sb.threads()
    );
    println!(
        "B/A per round ({rounds} rounds): median {:.3}, quartiles {:.3}–{:.3}",
        quantile(&mut q, 0.5),
        quantile(&mut q, 0.25),
        quantile(&mut q, 0.75)
    );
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
