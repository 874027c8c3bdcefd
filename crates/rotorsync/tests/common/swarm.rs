//! A swarm scenario written out as TOML text, for the multi-core tests
//! (shared by the library's and the CLI's tests through `#[path]`): a
//! leader `L` and `n - 1` followers `F1 …`, each follower receiving from 1–2
//! random earlier agents (so the leader roots a spanning tree), starting
//! within ±0.5 m, deterministic from `seed`.
// Each test file uses its own subset of these helpers.
#![allow(dead_code)]

/// How to build the swarm.
pub struct Swarm {
    /// Agents, leader included.
    pub n: usize,
    /// Final time [s].
    pub t_final: f64,
    /// Trace period [s].
    pub record_every: f64,
    /// `[sim]` lines added as they are (e.g. `integrator = "dopri5"`).
    pub sim_extra: String,
    /// Followers (indices 1..n) sent off towards `x = +bound`: they start
    /// `gap` metres short of `max_position = bound` at 1 m/s, with the
    /// leader as their only in-neighbour, so they all diverge at the same
    /// step with the same state.
    pub runaways: Vec<usize>,
    /// `(bound, gap)` for the runaways.
    pub bound_gap: (f64, f64),
    /// Random seed.
    pub seed: u64,
}

impl Default for Swarm {
    fn default() -> Self {
        Swarm {
            n: 200,
            t_final: 0.3,
            record_every: 0.001,
            sim_extra: String::new(),
            runaways: Vec::new(),
            bound_gap: (10.0, 0.0123),
            seed: 7,
        }
    }
}

/// A deterministic linear congruential generator.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 11
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() as f64 / (1u64 << 53) as f64)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn id(k: usize) -> String {
    if k == 0 { "L".into() } else { format!("F{k}") }
}

impl Swarm {
    /// The scenario text.
    pub fn toml(&self) -> String {
        let mut r = Lcg(self.seed);
        let mut s = format!(
            "name = \"swarm_{}\"\n[sim]\ndt = 0.001\nt_final = {}\nrecord_every = {}\n{}",
            self.n, self.t_final, self.record_every, self.sim_extra
        );
        if !self.runaways.is_empty() {
            s += &format!("[sim.bounds]\nmax_position = {}\n", self.bound_gap.0);
        }
        s += "\n[[agents]]\nid = \"L\"\ninitial = { altitude = 1.0 }\n\
              [agents.controller]\nkind = \"leader\"\n\
              [agents.controller.references]\naltitude = \"1 + 0.5*u(t-0.05)\"\nx = \"0.5*u(t-0.1)\"\n";
        let mut edges = String::new();
        for k in 1..self.n {
            let (x, y, h) = (
                r.uniform(-0.5, 0.5),
                r.uniform(-0.5, 0.5),
                1.0 + r.uniform(-0.5, 0.5),
            );
            let init = if self.runaways.contains(&k) {
                let (bound, gap) = self.bound_gap;
                format!("x = {}, y = 0.25, altitude = 1.0, u = 1.0", bound - gap)
            } else {
                format!("x = {x}, y = {y}, altitude = {h}")
            };
            s += &format!(
                "\n[[agents]]\nid = \"F{k}\"\ninitial = {{ {init} }}\n\
                 [agents.controller]\nkind = \"follower\"\n"
            );
            let mut from = vec![r.below(k)];
            if r.below(2) == 1 && k > 1 {
                let other = r.below(k);
                if other != from[0] {
                    from.push(other);
                }
            }
            if self.runaways.contains(&k) {
                from = vec![0];
            }
            for f in from {
                edges += &format!("  {{ from = \"{}\", to = \"F{k}\" }},\n", id(f));
            }
        }
        s += "\n[graph]\nedges = [\n";
        s += &edges;
        s += "]\n";
        s
    }
}
