//! Real-coded genetic algorithm with elitism.
//!
//! Each generation keeps the `elite_count` best members unchanged (they are not
//! re-evaluated: from generation 1 on, `ask` returns only the
//! `population − elite_count` new children), and breeds the rest:
//! `round(crossover_fraction · children)` children come from crossover of two
//! selected parents, the others are copies of one selected parent; each
//! child's genes are then mutated with probability `mutation_probability`
//! (crossover children only if `mutate_crossover_children`).
//!
//! The default configuration is the project's fast default (population 50,
//! 30 generations, i.e. 1 500 evaluations minus elites): tournament selection
//! of size 2, SBX crossover (η_c = 15, fraction 0.9), polynomial mutation
//! (η_m = 20, probability 1/n), 5 % elites. [`GaConfig::matlab_like`] is
//! closer to MATLAB's `ga`.

use super::exact::exact_via_json;
use super::{
    Algorithm, Core, Kind, OptimError, Stream, clip_unit, fitness_key, points_ok, ranking,
    reflect_unit, require, require_state,
};
use crate::scenario::{ScenarioError, with_defaults};
use serde::{Deserialize, Serialize};

/// How parents are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// Best of `tournament_size` members drawn uniformly with replacement.
    Tournament,
    /// MATLAB's default: rank fitness scaling (expectation ∝ 1/√rank) and
    /// stochastic universal sampling, parents then shuffled.
    StochasticUniform,
}

/// How two parents produce two children.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Crossover {
    /// Simulated binary crossover (Deb & Agrawal 1995), distribution index
    /// `eta_c`, each gene crossed with probability 1/2; children clipped.
    Sbx,
    /// BLX-α: each gene uniform on the parents' interval widened by
    /// `blend_alpha` times its length on both sides; children clipped.
    Blend,
    /// MATLAB's scattered crossover: a random binary mask picks each gene from
    /// one parent; the second child takes the complement.
    Scattered,
}

/// How a gene is mutated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mutation {
    /// Deb's bounded polynomial mutation, distribution index `eta_m`.
    Polynomial,
    /// Additive Gaussian noise, reflected at the bounds, of standard deviation
    /// `gaussian_sigma · (1 − gaussian_shrink · g / G)` at generation `g` of
    /// `G` (MATLAB's `mutationgaussian` with Scale and Shrink on a unit range).
    Gaussian,
}

/// Settings of the [`Ga`]; every field has a default (see [`Default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaConfig {
    /// Members per generation (default 50).
    pub population: usize,
    /// Maximum number of generations (default 30, the project's fast default).
    pub generations: usize,
    /// If set, the maximum number of generations is this times the dimension
    /// instead of `generations` (MATLAB uses 100).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub generations_per_dim: Option<usize>,
    /// Members carried over unchanged; default `max(1, round(0.05 · population))`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elite_count: Option<usize>,
    /// Parent selection scheme (default tournament).
    pub selection: Selection,
    /// Tournament size (default 2).
    pub tournament_size: usize,
    /// Crossover operator (default SBX).
    pub crossover: Crossover,
    /// Fraction of the non-elite children produced by crossover (default 0.9;
    /// accepts the alias `crossover_probability`).
    #[serde(alias = "crossover_probability")]
    pub crossover_fraction: f64,
    /// SBX distribution index η_c (default 15).
    pub eta_c: f64,
    /// BLX-α widening α (default 0.5).
    pub blend_alpha: f64,
    /// Mutation operator (default polynomial).
    pub mutation: Mutation,
    /// Per-gene mutation probability; default 1/n.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mutation_probability: Option<f64>,
    /// Polynomial mutation distribution index η_m (default 20).
    pub eta_m: f64,
    /// Initial standard deviation of Gaussian mutation, in units of the
    /// variable range (default 0.1).
    pub gaussian_sigma: f64,
    /// Fraction by which the Gaussian standard deviation shrinks linearly
    /// until the last generation (default 1, i.e. to zero).
    pub gaussian_shrink: f64,
    /// Whether crossover children are mutated too (default true; MATLAB: no).
    pub mutate_crossover_children: bool,
    /// Stall window in generations; 0 disables the stall test (default 50).
    pub stall_generations: usize,
    /// Relative improvement of the best fitness over the stall window below
    /// which the search stops: `f_old − f_new ≤ tolerance · (1 + |f_old|)`
    /// (default 1e-6).
    pub tolerance: f64,
}

impl Default for GaConfig {
    fn default() -> Self {
        Self {
            population: 50,
            generations: 30,
            generations_per_dim: None,
            elite_count: None,
            selection: Selection::Tournament,
            tournament_size: 2,
            crossover: Crossover::Sbx,
            crossover_fraction: 0.9,
            eta_c: 15.0,
            blend_alpha: 0.5,
            mutation: Mutation::Polynomial,
            mutation_probability: None,
            eta_m: 20.0,
            gaussian_sigma: 0.1,
            gaussian_shrink: 1.0,
            mutate_crossover_children: true,
            stall_generations: 50,
            tolerance: 1e-6,
        }
    }
}

impl GaConfig {
    /// A preset resembling MATLAB's `ga` defaults: population 200 (MATLAB
    /// uses 50 for up to five variables), at most 100·n generations, 5 %
    /// elites (10), crossover fraction 0.8 with scattered crossover and no
    /// mutation of crossover children, rank scaling with stochastic-uniform
    /// selection, Gaussian mutation of every gene (scale 1, shrink 1), stall
    /// after 50 generations with tolerance 1e-6. MATLAB switches to
    /// adaptive-feasible mutation when bounds are given; this preset keeps the
    /// Gaussian one, reflected at the bounds.
    pub fn matlab_like() -> Self {
        Self {
            population: 200,
            generations: 100,
            generations_per_dim: Some(100),
            elite_count: None,
            selection: Selection::StochasticUniform,
            tournament_size: 2,
            crossover: Crossover::Scattered,
            crossover_fraction: 0.8,
            mutation: Mutation::Gaussian,
            mutation_probability: Some(1.0),
            gaussian_sigma: 1.0,
            gaussian_shrink: 1.0,
            mutate_crossover_children: false,
            stall_generations: 50,
            tolerance: 1e-6,
            ..Self::default()
        }
    }

    /// Maximum number of generations for `dim` variables.
    pub fn max_generations(&self, dim: usize) -> usize {
        self.generations_per_dim
            .map_or(self.generations, |k| k.saturating_mul(dim))
    }

    /// Number of elites actually used.
    pub fn elites(&self) -> usize {
        self.elite_count
            .unwrap_or_else(|| ((0.05 * self.population as f64).round() as usize).max(1))
    }

    fn validate(&self, dim: usize) -> Result<(), OptimError> {
        let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
        let unit = |v: f64| (0.0..=1.0).contains(&v);
        require(self.population >= 2, "ga population must be at least 2")?;
        require(
            self.max_generations(dim) >= 1,
            "ga needs at least one generation",
        )?;
        require(
            self.elites() < self.population,
            "ga elite count must be smaller than the population",
        )?;
        require(
            (1..=self.population).contains(&self.tournament_size),
            "ga tournament size must be between 1 and the population",
        )?;
        require(
            unit(self.crossover_fraction),
            "ga crossover fraction must be in [0, 1]",
        )?;
        require(
            self.mutation_probability.is_none_or(unit),
            "ga mutation probability must be in [0, 1]",
        )?;
        require(
            finite_nonneg(self.eta_c) && finite_nonneg(self.eta_m),
            "ga distribution indices eta_c and eta_m must be finite and non-negative",
        )?;
        require(
            finite_nonneg(self.blend_alpha),
            "ga blend_alpha must be finite and non-negative",
        )?;
        require(
            finite_nonneg(self.gaussian_sigma),
            "ga gaussian_sigma must be finite and non-negative",
        )?;
        require(
            unit(self.gaussian_shrink),
            "ga gaussian_shrink must be in [0, 1]",
        )?;
        require(
            finite_nonneg(self.tolerance),
            "ga tolerance must be finite and non-negative",
        )
    }
}

/// Real-coded genetic algorithm; see the module documentation.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ga {
    #[serde(with = "super::exact")]
    config: GaConfig,
    /// Evaluated members of the generation being assembled: all of them after
    /// a `tell`, the elites once the next children have been bred.
    #[serde(with = "super::exact")]
    members: Vec<Vec<f64>>,
    #[serde(with = "super::exact")]
    fitness: Vec<f64>,
    /// Counters, the candidates to evaluate next (the children), best so far.
    #[serde(flatten)]
    pub(super) core: Core,
}

impl Ga {
    /// Breeds the children of the next generation from the evaluated
    /// `members`, leaving the elites in `members`.
    fn breed(&mut self) {
        let c = &self.config;
        let n = self.core.dim;
        let p = self.members.len();
        let mut rng = self.core.stream();
        let keys: Vec<f64> = self.fitness.iter().map(|&f| fitness_key(f)).collect();
        let order = ranking(&keys);
        let mut rank = vec![0usize; p];
        for (r, &i) in order.iter().enumerate() {
            rank[i] = r;
        }

        let elites = c.elites();
        let children = c.population - elites;
        let n_cross = ((c.crossover_fraction * children as f64).round() as usize).min(children);
        let n_pairs = n_cross.div_ceil(2);
        let n_parents = 2 * n_pairs + (children - n_cross);

        let parents: Vec<usize> = match c.selection {
            Selection::Tournament => (0..n_parents)
                .map(|_| {
                    let mut winner = rng.index(p);
                    for _ in 1..c.tournament_size {
                        let challenger = rng.index(p);
                        if rank[challenger] < rank[winner] {
                            winner = challenger;
                        }
                    }
                    winner
                })
                .collect(),
            Selection::StochasticUniform => {
                let mut chosen = stochastic_uniform(&order, n_parents, &mut rng);
                rng.shuffle(&mut chosen);
                chosen
            }
        };

        let pm = c.mutation_probability.unwrap_or(1.0 / n as f64);
        let g_max = c.max_generations(n).max(1) as f64;
        let shrink = (1.0 - c.gaussian_shrink * self.core.generation as f64 / g_max).max(0.0);
        let sigma = c.gaussian_sigma * shrink;
        let mutate = |x: &mut [f64], rng: &mut Stream| {
            for v in x.iter_mut() {
                if rng.chance(pm) {
                    *v = match c.mutation {
                        Mutation::Polynomial => polynomial_mutation(*v, c.eta_m, rng),
                        Mutation::Gaussian => reflect_unit(*v + sigma * rng.normal()),
                    };
                }
            }
        };

        let mut kids: Vec<Vec<f64>> = Vec::with_capacity(children);
        for pair in 0..n_pairs {
            let a = &self.members[parents[2 * pair]];
            let b = &self.members[parents[2 * pair + 1]];
            let (mut c1, mut c2) = match c.crossover {
                Crossover::Sbx => sbx(a, b, c.eta_c, &mut rng),
                Crossover::Blend => blend(a, b, c.blend_alpha, &mut rng),
                Crossover::Scattered => scattered(a, b, &mut rng),
            };
            if c.mutate_crossover_children {
                mutate(&mut c1, &mut rng);
                mutate(&mut c2, &mut rng);
            }
            kids.push(c1);
            if kids.len() < n_cross {
                kids.push(c2);
            }
        }
        for &parent in &parents[2 * n_pairs..] {
            let mut x = self.members[parent].clone();
            mutate(&mut x, &mut rng);
            kids.push(x);
        }

        let elite_members: Vec<Vec<f64>> = order[..elites]
            .iter()
            .map(|&i| self.members[i].clone())
            .collect();
        let elite_fitness: Vec<f64> = order[..elites].iter().map(|&i| self.fitness[i]).collect();
        self.members = elite_members;
        self.fitness = elite_fitness;
        self.core.pending = kids;
    }
}

/// Stochastic universal sampling of `count` members with rank-scaled
/// expectations ∝ 1/√rank (`order` lists members best first).
fn stochastic_uniform(order: &[usize], count: usize, rng: &mut Stream) -> Vec<usize> {
    let raw: Vec<f64> = (1..=order.len()).map(|r| 1.0 / (r as f64).sqrt()).collect();
    let total: f64 = raw.iter().sum();
    let scale = count as f64 / total;
    let mut chosen = Vec::with_capacity(count);
    let mut pointer = rng.uniform();
    let mut cumulative = 0.0;
    for (&member, &e) in order.iter().zip(&raw) {
        cumulative += e * scale;
        while chosen.len() < count && pointer < cumulative {
            chosen.push(member);
            pointer += 1.0;
        }
    }
    // Rounding can leave the last pointer just past the end.
    while chosen.len() < count {
        chosen.push(order[0]);
    }
    chosen
}

/// Simulated binary crossover of two parents.
fn sbx(a: &[f64], b: &[f64], eta: f64, rng: &mut Stream) -> (Vec<f64>, Vec<f64>) {
    let mut c1 = a.to_vec();
    let mut c2 = b.to_vec();
    for i in 0..a.len() {
        let u = rng.uniform();
        if rng.chance(0.5) && (a[i] - b[i]).abs() > 1e-14 {
            let beta = if u <= 0.5 {
                (2.0 * u).powf(1.0 / (eta + 1.0))
            } else {
                (1.0 / (2.0 * (1.0 - u))).powf(1.0 / (eta + 1.0))
            };
            c1[i] = clip_unit(0.5 * ((1.0 + beta) * a[i] + (1.0 - beta) * b[i]));
            c2[i] = clip_unit(0.5 * ((1.0 - beta) * a[i] + (1.0 + beta) * b[i]));
        }
    }
    (c1, c2)
}

/// BLX-α crossover of two parents.
fn blend(a: &[f64], b: &[f64], alpha: f64, rng: &mut Stream) -> (Vec<f64>, Vec<f64>) {
    let mut child = || -> Vec<f64> {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| {
                let (lo, hi) = (x.min(y), x.max(y));
                let d = hi - lo;
                clip_unit(lo - alpha * d + rng.uniform() * (1.0 + 2.0 * alpha) * d)
            })
            .collect()
    };
    let c1 = child();
    let c2 = child();
    (c1, c2)
}

/// Scattered (uniform-mask) crossover; the children are complementary.
fn scattered(a: &[f64], b: &[f64], rng: &mut Stream) -> (Vec<f64>, Vec<f64>) {
    let mut c1 = a.to_vec();
    let mut c2 = b.to_vec();
    for i in 0..a.len() {
        if rng.chance(0.5) {
            c1[i] = b[i];
            c2[i] = a[i];
        }
    }
    (c1, c2)
}

/// Deb's bounded polynomial mutation of one gene on `[0, 1]`.
fn polynomial_mutation(x: f64, eta: f64, rng: &mut Stream) -> f64 {
    let r = rng.uniform();
    let power = 1.0 / (eta + 1.0);
    let dq = if r < 0.5 {
        let xy = 1.0 - x;
        let val = 2.0 * r + (1.0 - 2.0 * r) * xy.powf(eta + 1.0);
        val.powf(power) - 1.0
    } else {
        let xy = x;
        let val = 2.0 * (1.0 - r) + 2.0 * (r - 0.5) * xy.powf(eta + 1.0);
        1.0 - val.powf(power)
    };
    clip_unit(x + dq)
}

impl Algorithm for Ga {
    type Config = GaConfig;

    /// A GA for `dim` variables; `initial` (already checked and clipped)
    /// becomes member 0 of generation 0, the others are uniform random.
    fn new(
        config: GaConfig,
        dim: usize,
        seed: u64,
        initial: Option<&[f64]>,
    ) -> Result<Self, OptimError> {
        config.validate(dim)?;
        let core = Core::random_population(dim, seed, config.population, initial);
        Ok(Self {
            config,
            members: Vec::new(),
            fitness: Vec::new(),
            core,
        })
    }

    fn advance(&mut self, told: Vec<Vec<f64>>, fitness: &[f64]) {
        self.members.extend(told);
        self.fitness.extend_from_slice(fitness);
        self.core.stop = self.core.limit_or_stall(
            self.config.max_generations(self.core.dim),
            self.config.stall_generations,
            self.config.tolerance,
        );
        self.breed();
    }

    fn validate_restored(&mut self) -> Result<(), OptimError> {
        let dim = self.core.dim;
        self.config
            .validate(dim)
            .map_err(|e| OptimError::InvalidState(e.to_string()))?;
        let elites = if self.core.generation == 0 {
            0
        } else {
            self.config.elites()
        };
        require_state(
            self.members.len() == elites && self.fitness.len() == elites,
            "ga population sizes inconsistent with the configuration",
        )?;
        require_state(points_ok(&self.members, dim), "ga members malformed")?;
        self.core.validate(self.config.population - elites, "ga")
    }
}

exact_via_json!(GaConfig);

impl Kind for GaConfig {
    type Optimizer = Ga;

    fn population_size(&self, _dim: usize) -> usize {
        self.population
    }

    fn max_generations(&self, dim: usize) -> usize {
        GaConfig::max_generations(self, dim)
    }

    fn planned_evaluations(&self, dim: usize) -> usize {
        let later = self.population.saturating_sub(self.elites());
        let g = GaConfig::max_generations(self, dim);
        self.population
            .saturating_add(g.saturating_sub(1).saturating_mul(later))
    }

    fn set_budget(&mut self, population: Option<usize>, generations: Option<usize>) {
        if let Some(p) = population {
            self.population = p;
        }
        if let Some(g) = generations {
            self.generations = g;
            self.generations_per_dim = None;
        }
    }

    const PRESETS: &'static [&'static str] = &["matlab"];

    fn preset(name: &str) -> Option<Self> {
        (name == "matlab").then(Self::matlab_like)
    }

    /// `generations` given without `generations_per_dim` replaces a preset's
    /// per-dimension rule.
    fn from_table(mut base: Self, table: &toml::Table) -> Result<Self, ScenarioError> {
        if table.contains_key("generations") && !table.contains_key("generations_per_dim") {
            base.generations_per_dim = None;
        }
        with_defaults(&base, Some(table), "optimizer")
    }
}

#[cfg(test)]
mod tests {
    use super::super::testfns::{max_distance, rastrigin, rosenbrock, solve, sphere};
    use super::super::{OptimizerConfig, StopReason, minimize};
    use super::*;

    fn run(config: GaConfig, dim: usize, seed: u64, f: fn(&[f64]) -> f64) -> (Vec<f64>, f64) {
        let (x, fx, _) = solve(OptimizerConfig::Ga(config), dim, seed, f);
        (x, fx)
    }

    #[test]
    fn finds_sphere_minimum_in_5d() {
        // Budget: 50 × 100 = 5 000 evaluations (minus elites).
        for seed in [1, 2] {
            let cfg = GaConfig {
                generations: 100,
                ..GaConfig::default()
            };
            let (x, f) = run(cfg, 5, seed, sphere);
            assert!(f < 2e-3, "seed {seed}: f = {f}");
            assert!(max_distance(&x) < 0.01, "seed {seed}: {x:?}");
        }
    }

    #[test]
    fn finds_rosenbrock_minimum_in_4d() {
        // Budget: 100 × 300 = 30 000 evaluations.
        let cfg = GaConfig {
            population: 100,
            generations: 300,
            ..GaConfig::default()
        };
        // A GA creeps along Rosenbrock's valley: only a modest tolerance.
        let (x, f) = run(cfg, 4, 3, rosenbrock);
        assert!(f < 0.5, "f = {f}");
        assert!(max_distance(&x) < 0.15, "{x:?}");
    }

    #[test]
    fn gets_close_on_rastrigin_in_3d() {
        // Budget: 100 × 100 = 10 000 evaluations.
        let cfg = GaConfig {
            population: 100,
            generations: 100,
            ..GaConfig::default()
        };
        let (x, f) = run(cfg, 3, 4, rastrigin);
        assert!(f < 0.05, "f = {f}");
        assert!(max_distance(&x) < 0.01, "{x:?}");
    }

    #[test]
    fn matlab_like_preset_converges_on_sphere() {
        let cfg = GaConfig {
            generations_per_dim: Some(12), // 60 generations × 200 at n = 5
            ..GaConfig::matlab_like()
        };
        assert_eq!(cfg.max_generations(5), 60);
        assert_eq!(cfg.elites(), 10);
        let (x, f) = run(cfg, 5, 9, sphere);
        assert!(f < 0.05, "f = {f}");
        assert!(max_distance(&x) < 0.03, "{x:?}");
        assert_eq!(GaConfig::matlab_like().max_generations(8), 800);
    }

    #[test]
    fn initial_point_is_member_zero_and_elites_are_not_re_evaluated() {
        let initial = [0.3, 0.3, 0.3];
        let mut opt = OptimizerConfig::Ga(GaConfig::default())
            .build(3, 1, Some(&initial))
            .unwrap();
        let first = opt.ask();
        assert_eq!(first.len(), 50);
        assert_eq!(first[0], initial.to_vec());
        opt.tell(&first.iter().map(|x| sphere(x)).collect::<Vec<_>>())
            .unwrap();
        assert_eq!(opt.best().unwrap(), (initial.to_vec(), 0.0));
        let second = opt.ask();
        assert_eq!(second.len(), 50 - 3); // elites: round(0.05 · 50) = 3
    }

    #[test]
    fn stops_on_stall_of_a_flat_function() {
        let cfg = GaConfig {
            generations: 1000,
            stall_generations: 10,
            ..GaConfig::default()
        };
        let mut opt = OptimizerConfig::Ga(cfg).build(2, 1, None).unwrap();
        minimize(opt.as_mut(), |c| vec![1.0; c.len()]).unwrap();
        assert_eq!(opt.stop_reason(), Some(StopReason::Stall));
        assert_eq!(opt.generation(), 11);
    }

    #[test]
    fn operators_keep_genes_in_bounds() {
        let mut rng = Stream::new(5, 0);
        for _ in 0..2000 {
            let x = rng.uniform();
            let y = polynomial_mutation(x, 20.0, &mut rng);
            assert!((0.0..=1.0).contains(&y));
            let a = [rng.uniform(), 0.0, 1.0];
            let b = [rng.uniform(), 1.0, 1.0];
            for (c1, c2) in [
                sbx(&a, &b, 15.0, &mut rng),
                blend(&a, &b, 0.5, &mut rng),
                scattered(&a, &b, &mut rng),
            ] {
                assert!(c1.iter().chain(&c2).all(|v| (0.0..=1.0).contains(v)));
            }
        }
        let order: Vec<usize> = (0..10).collect();
        let picked = stochastic_uniform(&order, 30, &mut rng);
        assert_eq!(picked.len(), 30);
        let best_count = picked.iter().filter(|&&i| i == 0).count();
        let worst_count = picked.iter().filter(|&&i| i == 9).count();
        assert!(best_count > worst_count, "{best_count} vs {worst_count}");
    }
}
