//! Differential evolution, DE/rand/1/bin (Storn & Price 1997).
//!
//! For each target `x_i` a mutant `v = x_r1 + F·(x_r2 − x_r3)` (r1, r2, r3
//! distinct and different from i) is crossed binomially with the target
//! (probability `cr` per coordinate, at least one coordinate from the mutant);
//! a mutant coordinate outside `[0, 1]` is replaced by the midpoint between the
//! target's coordinate and the violated bound. The trial replaces its target
//! if it is not worse. Defaults: F = 0.7, CR = 0.9, population 10·n, 30
//! generations (the project's fast default), stall test as in the GA.

use super::exact::exact_via_json;
use super::{
    Algorithm, Core, Kind, OptimError, fitness_key, points_ok, require, require_state,
    set_budget_fields,
};
use serde::{Deserialize, Serialize};

/// Settings of [`De`]; every field has a default (see [`Default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeConfig {
    /// Population size; default `max(10·n, 4)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub population: Option<usize>,
    /// Differential weight F (default 0.7).
    pub f: f64,
    /// Crossover probability CR (default 0.9).
    pub cr: f64,
    /// Maximum number of generations (default 30).
    pub generations: usize,
    /// Stall window in generations; 0 disables the stall test (default 50).
    pub stall_generations: usize,
    /// Relative stall tolerance, as in the GA (default 1e-6).
    pub tolerance: f64,
}

impl Default for DeConfig {
    fn default() -> Self {
        Self {
            population: None,
            f: 0.7,
            cr: 0.9,
            generations: 30,
            stall_generations: 50,
            tolerance: 1e-6,
        }
    }
}

impl DeConfig {
    /// Population size for `dim` variables.
    pub fn population_size(&self, dim: usize) -> usize {
        self.population.unwrap_or((10 * dim).max(4))
    }

    fn validate(&self, dim: usize) -> Result<(), OptimError> {
        require(
            self.population_size(dim) >= 4,
            "de population must be at least 4",
        )?;
        require(
            self.f.is_finite() && self.f > 0.0 && self.f <= 2.0,
            "de weight f must be in (0, 2]",
        )?;
        require(
            (0.0..=1.0).contains(&self.cr),
            "de crossover probability cr must be in [0, 1]",
        )?;
        require(self.generations >= 1, "de needs at least one generation")?;
        require(
            self.tolerance.is_finite() && self.tolerance >= 0.0,
            "de tolerance must be finite and non-negative",
        )
    }
}

/// Differential evolution; see the module documentation.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct De {
    #[serde(with = "super::exact")]
    config: DeConfig,
    /// Evaluated population (empty before generation 0 is told).
    #[serde(with = "super::exact")]
    members: Vec<Vec<f64>>,
    #[serde(with = "super::exact")]
    fitness: Vec<f64>,
    /// Counters, the candidates to evaluate (the initial population, then one
    /// trial per member), best so far.
    #[serde(flatten)]
    pub(super) core: Core,
}

impl De {
    /// Builds one trial vector per member from the stream of this generation.
    fn trials(&self) -> Vec<Vec<f64>> {
        let np = self.members.len();
        let n = self.core.dim;
        let mut rng = self.core.stream();
        (0..np)
            .map(|i| {
                let mut pick = |taken: &[usize]| loop {
                    let r = rng.index(np);
                    if !taken.contains(&r) {
                        break r;
                    }
                };
                let r1 = pick(&[i]);
                let r2 = pick(&[i, r1]);
                let r3 = pick(&[i, r1, r2]);
                let j_rand = rng.index(n);
                let (target, a, b, c) = (
                    &self.members[i],
                    &self.members[r1],
                    &self.members[r2],
                    &self.members[r3],
                );
                (0..n)
                    .map(|j| {
                        if rng.chance(self.config.cr) || j == j_rand {
                            let v = a[j] + self.config.f * (b[j] - c[j]);
                            if v < 0.0 {
                                0.5 * target[j]
                            } else if v > 1.0 {
                                0.5 * (target[j] + 1.0)
                            } else {
                                v
                            }
                        } else {
                            target[j]
                        }
                    })
                    .collect()
            })
            .collect()
    }
}

impl Algorithm for De {
    type Config = DeConfig;

    /// A DE for `dim` variables; `initial` becomes member 0 of generation 0.
    fn new(
        config: DeConfig,
        dim: usize,
        seed: u64,
        initial: Option<&[f64]>,
    ) -> Result<Self, OptimError> {
        config.validate(dim)?;
        let core = Core::random_population(dim, seed, config.population_size(dim), initial);
        Ok(Self {
            config,
            members: Vec::new(),
            fitness: Vec::new(),
            core,
        })
    }

    fn advance(&mut self, told: Vec<Vec<f64>>, fitness: &[f64]) {
        if self.core.generation == 1 {
            self.members = told;
            self.fitness = fitness.to_vec();
        } else {
            for (i, (trial, &f)) in told.into_iter().zip(fitness).enumerate() {
                if fitness_key(f) <= fitness_key(self.fitness[i]) {
                    self.members[i] = trial;
                    self.fitness[i] = f;
                }
            }
        }
        self.core.stop = self.core.limit_or_stall(
            self.config.generations,
            self.config.stall_generations,
            self.config.tolerance,
        );
        self.core.pending = self.trials();
    }

    fn validate_restored(&mut self) -> Result<(), OptimError> {
        let dim = self.core.dim;
        self.config
            .validate(dim)
            .map_err(|e| OptimError::InvalidState(e.to_string()))?;
        let np = self.config.population_size(dim);
        let evaluated = if self.core.generation == 0 { 0 } else { np };
        require_state(
            self.members.len() == evaluated && self.fitness.len() == evaluated,
            "de population sizes inconsistent with the configuration",
        )?;
        require_state(points_ok(&self.members, dim), "de members malformed")?;
        self.core.validate(np, "de")
    }
}

exact_via_json!(DeConfig);

impl Kind for DeConfig {
    type Optimizer = De;

    fn population_size(&self, dim: usize) -> usize {
        DeConfig::population_size(self, dim)
    }

    fn max_generations(&self, _dim: usize) -> usize {
        self.generations
    }

    fn set_budget(&mut self, population: Option<usize>, generations: Option<usize>) {
        set_budget_fields(
            (&mut self.population, &mut self.generations),
            population,
            generations,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::super::testfns::{max_distance, rosenbrock, solve, sphere};
    use super::super::{Optimizer, OptimizerConfig};
    use super::*;

    fn run(config: DeConfig, dim: usize, seed: u64, f: fn(&[f64]) -> f64) -> (Vec<f64>, f64) {
        let (x, fx, _) = solve(OptimizerConfig::De(config), dim, seed, f);
        (x, fx)
    }

    #[test]
    fn finds_sphere_minimum_in_5d() {
        // Budget: 50 × 150 = 7 500 evaluations.
        let cfg = DeConfig {
            generations: 150,
            ..DeConfig::default()
        };
        let (x, f) = run(cfg, 5, 1, sphere);
        assert!(f < 1e-6, "f = {f}");
        assert!(max_distance(&x) < 1e-3, "{x:?}");
    }

    #[test]
    fn finds_rosenbrock_minimum_in_4d() {
        // Budget: 40 × 600 = 24 000 evaluations.
        let cfg = DeConfig {
            generations: 600,
            ..DeConfig::default()
        };
        let (x, f) = run(cfg, 4, 2, rosenbrock);
        assert!(f < 1e-4, "f = {f}");
        assert!(max_distance(&x) < 0.01, "{x:?}");
    }

    #[test]
    fn population_is_never_worse_after_selection() {
        let mut opt = De::new(DeConfig::default(), 3, 4, None).unwrap();
        let mut previous: Option<Vec<f64>> = None;
        for _ in 0..10 {
            let c = opt.ask();
            let f: Vec<f64> = c.iter().map(|x| sphere(x)).collect();
            opt.tell(&f).unwrap();
            if let Some(prev) = &previous {
                assert!(opt.fitness.iter().zip(prev).all(|(a, b)| a <= b));
            }
            previous = Some(opt.fitness.clone());
        }
    }
}
