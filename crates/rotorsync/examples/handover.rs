//! The time one cache line takes to go from one core to another on this
//! machine: two threads pass a counter back and forth through one atomic
//! word (each waits for the other's value, then writes its own), and the
//! time per pass is printed. On a shared virtual machine it changes as the
//! host moves the virtual CPUs (seen here: 60 ns to 260 ns within an hour),
//! and with it what two threads stepping one team gain over one
//! (`docs/performance.md`, "Swarms at scale"): run it beside
//! `scripts/scale-ratios.sh` to tell the machine from the code.
//!
//! ```text
//! cargo run --release -p rotorsync --example handover -- [PASSES] [REPEATS]
//! ```

use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// The word, on a line of its own.
#[repr(align(128))]
struct Line(AtomicU64);

/// Passes the counter `passes` times each way; nanoseconds per one-way pass.
fn handover(passes: u64) -> f64 {
    let line = Line(AtomicU64::new(0));
    // Waits for `v`, then hands over `v + 1`; `first` is 0 or 1.
    let play = |first: u64| {
        let mut v = first;
        while v < 2 * passes {
            while line.0.load(Ordering::Acquire) != v {
                std::hint::spin_loop();
            }
            line.0.store(v + 1, Ordering::Release);
            v += 2;
        }
    };
    std::thread::scope(|s| {
        // (The other thread's start, tens of microseconds, is in the time:
        // a small part of 10^5 passes.)
        let t0 = Instant::now();
        let other = s.spawn(|| play(1));
        play(0);
        let _ = other.join();
        t0.elapsed().as_nanos() as f64 / (2 * passes) as f64
    })
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, default: u64| match args.get(i) {
        None => Ok(default),
        Some(s) => s
            .parse::<u64>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("`{s}`: not a positive whole number")),
    };
    let (passes, repeats) = match (num(0, 200_000), num(1, 5)) {
        (Ok(p), Ok(r)) => (p, r),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("error: {e} (usage: handover [PASSES] [REPEATS])");
            return ExitCode::from(2);
        }
    };
    let mut ns: Vec<f64> = (0..repeats).map(|_| handover(passes)).collect();
    ns.sort_by(f64::total_cmp);
    println!(
        "core-to-core hand-over: median {:.0} ns, range {:.0}–{:.0} ns ({repeats} × {passes} passes)",
        ns[ns.len() / 2],
        ns[0],
        ns[ns.len() - 1]
    );
    ExitCode::SUCCESS
}
