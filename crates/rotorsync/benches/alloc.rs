//! Checks that the stepping loop allocates nothing per step, with a counting
//! global allocator: `Simulation::run` over T and over 2T seconds of the same
//! scenario must make the same number of allocations (what `run` allocates
//! once, e.g. the metrics report, does not depend on the length of the run).
//! Both without a trace and with a streaming trace sink (a sink that
//! formats every value of every row into one reused line, as the CLI's CSV
//! writer does, and throws it away): the simulation's row buffer is sized at
//! construction.
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-perf cargo bench -p rotorsync --bench alloc
//! ```
//!
//! The parallel path too: an 80-agent swarm stepped on two threads (the
//! simulation's crew, started by `set_threads` before the count).
//!
//! Also the consensus run with sensors, drag and turbulence on
//! (`sensors_wind`).
//!
//! A plain `harness = false` program: it prints the counts and exits with an
//! error when a run allocates per step.

use rotorsync::sim::{TraceError, TraceRow, TraceSelection, TraceSink};
use rotorsync::{Scenario, Simulation};
use std::alloc::{GlobalAlloc, Layout, System};
use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};

#[path = "../tests/common/swarm.rs"]
mod swarm;

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static BYTES: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(layout.size(), Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(new_size, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// A streaming sink that formats each row into one reused line.
struct Discard {
    selection: TraceSelection,
    line: String,
    rows: usize,
}

impl TraceSink for Discard {
    fn begin(&mut self, _: &[String]) -> Result<(), TraceError> {
        self.line.reserve(1 << 16);
        Ok(())
    }
    fn row(&mut self, row: &TraceRow<'_>) -> Result<(), TraceError> {
        self.line.clear();
        let line = &mut self.line;
        let _ = write!(line, "{}", row.t);
        self.selection.for_each_value(row, |v| {
            let _ = write!(line, ",{v}");
        });
        self.rows += 1;
        Ok(())
    }
}

/// How `run()` is called.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Threads {
    /// The sequential loop.
    One,
    /// Two threads.
    Two,
}

/// Allocations (count, bytes) made by `run()` alone, and the steps run.
fn count_run(sc: &Scenario, record: bool, threads: Threads) -> (usize, usize, usize) {
    let sink = record.then(|| Discard {
        selection: TraceSelection::default(),
        line: String::new(),
        rows: 0,
    });
    let mut sim = Simulation::with_sink(sc.clone(), sink).expect("simulation builds");
    if threads == Threads::Two {
        sim.set_threads(2).expect("two threads");
        assert_eq!(sim.threads(), 2, "the parallel path");
    }
    let (a0, b0) = (ALLOCS.load(Ordering::SeqCst), BYTES.load(Ordering::SeqCst));
    let out = sim.run();
    let (a1, b1) = (ALLOCS.load(Ordering::SeqCst), BYTES.load(Ordering::SeqCst));
    assert!(out.failure.is_none(), "{:?}", out.failure);
    if record {
        assert!(
            sim.sink().as_ref().is_some_and(|d| d.rows > 1),
            "no rows recorded"
        );
    }
    (a1 - a0, b1 - b0, out.steps)
}

fn with_t_final(text: &str, t_final: f64) -> String {
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("t_final") {
            out += &format!("t_final = {t_final}\n");
        } else {
            out += line;
            out.push('\n');
        }
    }
    out
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` runs it too.
    let cases: [(&str, &str); 6] = [
        (
            "hover",
            include_str!("../../../scenarios/examples/hover.toml"),
        ),
        (
            "wind_gust",
            include_str!("../../../scenarios/examples/wind_gust.toml"),
        ),
        (
            "leader_step",
            include_str!("../../../scenarios/examples/leader_step.toml"),
        ),
        (
            "consensus",
            include_str!("../../../scenarios/paper/consensus.toml"),
        ),
        (
            "switching",
            include_str!("../../../scenarios/paper/switching.toml"),
        ),
        ("helix", include_str!("../../../scenarios/paper/helix.toml")),
    ];
    let swarm = swarm::Swarm {
        n: 80,
        t_final: 2.0,
        record_every: 0.01,
        ..swarm::Swarm::default()
    }
    .toml();
    // The consensus run with sensors (noise, bias walks, held samples),
    // airframe drag and Dryden turbulence on every agent.
    let imperfect = format!(
        "{}\n[vehicle]\ndrag_linear = 0.1\ndrag_quadratic = 0.01\n[wind]\nmean = [2.0, 1.0, 0.0]\nw20 = 5.0\n",
        include_str!("../../../scenarios/examples/noisy_sensors.toml")
    );
    let mut runs: Vec<(&str, &str, Threads)> =
        cases.iter().map(|&(n, t)| (n, t, Threads::One)).collect();
    runs.push(("sensors_wind", &imperfect, Threads::One));
    runs.push(("swarm_80 x2", &swarm, Threads::Two));
    let mut bad = Vec::new();
    for (name, text, threads) in runs {
        for record in [false, true] {
            let short = Scenario::from_toml_str(&with_t_final(text, 2.0), name).unwrap();
            let long = Scenario::from_toml_str(&with_t_final(text, 4.0), name).unwrap();
            let (n1, b1, s1) = count_run(&short, record, threads);
            let (n2, b2, s2) = count_run(&long, record, threads);
            let ok = n1 == n2;
            println!(
                "{name:12} record={record:5}: {s1:5} steps -> {n1} allocs ({b1} B), \
                 {s2:5} steps -> {n2} allocs ({b2} B) {}",
                if ok { "ok" } else { "ALLOCATES PER STEP" }
            );
            if !ok {
                bad.push(format!("{name} (record={record})"));
            }
        }
    }
    if !bad.is_empty() {
        eprintln!("per-step allocations in: {}", bad.join(", "));
        std::process::exit(1);
    }
}
