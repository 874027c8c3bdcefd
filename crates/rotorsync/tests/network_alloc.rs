//! With a `[network]` the stepping loop still allocates nothing per step:
//! `run()` over T and over 2T seconds of the same scenario makes the same
//! number of allocations (a counting global allocator; one test in this
//! binary, so nothing else allocates meanwhile). Every network feature is
//! on: random latency with jitter, bursty loss, range, failures, event
//! triggers, extrapolation, `max_age`, both delay models, a switching
//! graph, and the parallel path of an 80-agent swarm.

#[path = "common/swarm.rs"]
mod swarm;

use rotorsync::{Scenario, Simulation};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `run()` alone over `t_final` seconds of `src`, on
/// `threads` threads.
fn allocations(src: &str, t_final: f64, threads: usize) -> usize {
    let src = src.replace("t_final = 1.0", &format!("t_final = {t_final}"));
    let sc = Scenario::from_toml_str(&src, "alloc").unwrap();
    let mut sim = Simulation::new(sc).unwrap();
    sim.set_threads(threads).unwrap();
    assert_eq!(sim.threads(), threads);
    let before = ALLOCS.load(Ordering::SeqCst);
    let out = sim.run();
    let after = ALLOCS.load(Ordering::SeqCst);
    assert!(out.failure.is_none(), "{:?}", out.failure);
    assert!(out.metrics.network.is_some());
    after - before
}

const NETWORK: &str = "\
latency = { dist = \"normal\", mean = 0.003, sd = 0.002, max = 0.01 }
jitter = 0.0005
phase = \"random\"
broadcast_period = 0.002
loss = { model = \"gilbert_elliott\", p_gb = 0.05, p_bg = 0.3, loss_good = 0.02 }
range = 1.3
max_age = 0.05
extrapolate = true
trigger = { threshold = 0.001, max_interval = 0.02 }
";

#[test]
fn the_network_allocates_nothing_per_step() {
    let three = format!(
        "[sim]\ndt = 0.001\nt_final = 1.0\n\
         [[agents]]\nid = \"L\"\ninitial = {{ altitude = 1.0 }}\n\
         controller = {{ kind = \"leader\", references = {{ x = \"0.5*u(t-0.2)\" }} }}\n\
         [[agents]]\nid = \"F1\"\ninitial = {{ x = 0.5, altitude = 1.0 }}\ncontroller = {{ kind = \"follower\" }}\n\
         [[agents]]\nid = \"F2\"\ninitial = {{ x = -0.5, altitude = 1.0 }}\ncontroller = {{ kind = \"follower\" }}\n\
         [graph]\nedges = [{{ from = \"L\", to = \"F1\" }}, {{ from = \"L\", to = \"F2\" }}, {{ from = \"F1\", to = \"F2\" }}]\n\
         [[graph.schedule]]\nt = 0.4\nedges = [{{ from = \"L\", to = \"F1\" }}, {{ from = \"F1\", to = \"F2\" }}]\n\
         [network]\n{NETWORK}\
         [[network.failures]]\nfrom = \"L\"\nto = \"F1\"\nt_start = 0.3\nt_end = 0.6\n"
    );
    // The paper's stiff altitude and yaw gains do not survive milliseconds
    // of delay in the whole consensus term: softer ones for `uniform`.
    let uniform = three.replace(
        "[network]\n",
        "[consensus]\nK_z1 = 30.0\nK_z2 = 8.0\nK_psi1 = 0.5\nK_psi2 = 0.05\ngravity_feedforward = true\n\
         [network]\ndelay_model = \"uniform\"\n",
    );
    let swarm = format!(
        "{}\n[network]\n{NETWORK}",
        swarm::Swarm {
            n: 80,
            t_final: 1.0,
            ..swarm::Swarm::default()
        }
        .toml()
    );
    for (name, src, threads) in [
        ("three", &three, 1),
        ("three uniform", &uniform, 1),
        ("swarm of 80 on 2 threads", &swarm, 2),
    ] {
        // The counter is global: an allocation of another thread of the test
        // process (the harness) can land in one measurement. It only ever
        // adds, so the least of three runs is the run's own; an allocation
        // per step would add hundreds to every long run.
        let least = |t: f64| (0..3).map(|_| allocations(src, t, threads)).min().unwrap();
        let short = least(0.5);
        let long = least(1.0);
        assert_eq!(short, long, "{name}: allocations grow with the run");
    }
}
