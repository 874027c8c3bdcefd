//! CMA-ES: the (μ/μ_w, λ) covariance matrix adaptation evolution strategy.
//!
//! Follows N. Hansen, "The CMA Evolution Strategy: A Tutorial"
//! (arXiv:1604.00772), Appendix A, without active CMA (positive weights
//! only): sampling `x_k = m + σ·B·D·z_k`, weighted recombination of the best
//! μ = ⌊λ/2⌋, cumulative step-size adaptation (CSA) of σ, and the rank-one plus
//! rank-μ covariance update with the `h_σ` stall of the evolution path. The
//! eigendecomposition `C = B·D²·Bᵀ` is recomputed every generation (cheap at
//! the n ≤ 20 this is meant for).
//!
//! # Bounds
//!
//! Samples are drawn unconstrained; `ask` returns them clipped into `[0,1]^n`
//! and the caller evaluates the clipped points. For ranking and the update the
//! optimizer uses the unclipped samples with the penalised fitness
//!
//! `f(clip(x)) + w·‖x − clip(x)‖²`, `w = penalty_weight · IQR(f) / (σ² · mean(diag C))`,
//!
//! where IQR is the interquartile range of the generation's finite fitness
//! values (floored at `1e-12·(1 + |median|)`): a sample one standard deviation
//! outside the cube costs about one IQR, so the mean is pulled back inside
//! whatever the scale of the objective. [`Optimizer::best`] reports clipped
//! points with their unpenalised fitness.
//!
//! Default budget: λ = 4 + ⌊3 ln n⌋ samples for 150 generations (1 500
//! evaluations at n = 8, like the GA's fast default).

use super::exact::exact_via_json;
use super::{
    Algorithm, Core, Kind, OptimError, StopReason, clip_unit, fitness_key, ranking, require,
    require_state, set_budget_fields,
};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Settings of [`CmaEs`]; every field has a default (see [`Default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CmaEsConfig {
    /// Offspring per generation λ; default `4 + ⌊3 ln n⌋`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub population: Option<usize>,
    /// Initial step size σ₀ in units of the unit cube (default 0.3).
    pub sigma0: f64,
    /// Maximum number of generations (default 150).
    pub generations: usize,
    /// Stop when the best values of the last `10 + ⌈30 n / λ⌉` generations and
    /// all values of the current one span less than this (default 1e-12).
    pub tol_fun: f64,
    /// Stop when `σ·√C_ii` and `σ·|p_c,i|` are below this in every coordinate
    /// (default 1e-11).
    pub tol_x: f64,
    /// Stop when the condition number of C exceeds this (default 1e14).
    pub max_condition: f64,
    /// Multiplier of the boundary penalty weight (default 1; 0 disables the
    /// penalty, leaving plain clipping).
    pub penalty_weight: f64,
}

impl Default for CmaEsConfig {
    fn default() -> Self {
        Self {
            population: None,
            sigma0: 0.3,
            generations: 150,
            tol_fun: 1e-12,
            tol_x: 1e-11,
            max_condition: 1e14,
            penalty_weight: 1.0,
        }
    }
}

impl CmaEsConfig {
    /// Offspring per generation λ for `dim` variables.
    pub fn lambda(&self, dim: usize) -> usize {
        self.population
            .unwrap_or_else(|| 4 + (3.0 * (dim as f64).ln()).floor() as usize)
    }

    fn validate(&self, dim: usize) -> Result<(), OptimError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        require(self.lambda(dim) >= 2, "cmaes population must be at least 2")?;
        require(
            positive(self.sigma0),
            "cmaes sigma0 must be positive and finite",
        )?;
        require(self.generations >= 1, "cmaes needs at least one generation")?;
        require(
            self.tol_fun >= 0.0 && self.tol_x >= 0.0 && self.max_condition > 1.0,
            "cmaes tolerances must be non-negative and max_condition above 1",
        )?;
        require(
            self.penalty_weight.is_finite() && self.penalty_weight >= 0.0,
            "cmaes penalty_weight must be finite and non-negative",
        )
    }
}

/// Strategy parameters derived from `n` and λ (tutorial, Table 1).
#[derive(Debug, Clone, Default)]
struct Params {
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    /// E‖N(0, I)‖.
    chi_n: f64,
    /// Length of the TolFun history window.
    tol_fun_window: usize,
}

impl Params {
    fn new(n: usize, lambda: usize) -> Self {
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        let tol_fun_window = 10 + (30 * n).div_ceil(lambda);
        Self {
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
            tol_fun_window,
        }
    }
}

/// CMA-ES with ask/tell, deterministic seeding and checkpointing; see the
/// module documentation.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmaEs {
    #[serde(with = "super::exact")]
    config: CmaEsConfig,
    lambda: usize,
    #[serde(with = "super::exact")]
    mean: Vec<f64>,
    #[serde(with = "super::exact")]
    sigma: f64,
    /// Covariance matrix C, column-major n × n.
    #[serde(with = "super::exact")]
    cov: Vec<f64>,
    /// Eigenvectors B of C, column-major n × n.
    #[serde(with = "super::exact")]
    basis: Vec<f64>,
    /// Square roots D of the eigenvalues of C.
    #[serde(with = "super::exact")]
    scales: Vec<f64>,
    #[serde(with = "super::exact")]
    p_sigma: Vec<f64>,
    #[serde(with = "super::exact")]
    p_c: Vec<f64>,
    /// Unclipped steps y_k = B·D·z_k of the outstanding samples.
    #[serde(with = "super::exact")]
    pending_y: Vec<Vec<f64>>,
    /// Best penalised value of each recent generation (TolFun window).
    #[serde(with = "super::exact")]
    recent_best: Vec<f64>,
    /// Counters, the clipped samples as asked, best so far.
    #[serde(flatten)]
    pub(super) core: Core,
    #[serde(skip)]
    params: Params,
}

impl CmaEs {
    /// Unclipped sample `m + σ·y`.
    fn point(&self, y: &[f64]) -> Vec<f64> {
        self.mean
            .iter()
            .zip(y)
            .map(|(m, yi)| m + self.sigma * yi)
            .collect()
    }

    /// Draws the next generation from the stream of the current generation.
    fn sample(&mut self) {
        let n = self.core.dim;
        let mut rng = self.core.stream();
        let basis = DMatrix::from_column_slice(n, n, &self.basis);
        let mut ys = Vec::with_capacity(self.lambda);
        let mut xs = Vec::with_capacity(self.lambda);
        for _ in 0..self.lambda {
            let dz = DVector::from_iterator(n, self.scales.iter().map(|d| d * rng.normal()));
            let y: Vec<f64> = (&basis * dz).iter().copied().collect();
            xs.push(self.point(&y).into_iter().map(clip_unit).collect());
            ys.push(y);
        }
        self.pending_y = ys;
        self.core.pending = xs;
    }

    /// Boundary-penalised ranking keys of the outstanding samples.
    fn penalised_keys(&self, fitness: &[f64]) -> Vec<f64> {
        let mut finite: Vec<f64> = fitness.iter().copied().filter(|f| f.is_finite()).collect();
        finite.sort_by(f64::total_cmp);
        let weight = if finite.is_empty() || self.config.penalty_weight == 0.0 {
            0.0
        } else {
            let q = |p: f64| finite[((finite.len() - 1) as f64 * p).round() as usize];
            let median = q(0.5);
            let iqr = (q(0.75) - q(0.25)).max(1e-12 * (1.0 + median.abs()));
            let n = self.core.dim;
            let mean_var = (0..n).map(|i| self.cov[i * n + i]).sum::<f64>() / n as f64;
            self.config.penalty_weight * iqr / (self.sigma * self.sigma * mean_var)
        };
        fitness
            .iter()
            .zip(&self.pending_y)
            .map(|(&f, y)| {
                let outside: f64 = self
                    .point(y)
                    .iter()
                    .map(|&x| (x - clip_unit(x)).powi(2))
                    .sum();
                let key = if outside > 0.0 && weight.is_finite() {
                    fitness_key(f) + weight * outside
                } else {
                    fitness_key(f)
                };
                if key.is_nan() { f64::INFINITY } else { key }
            })
            .collect()
    }

    /// One CMA-ES update from penalised keys (tutorial, Appendix A).
    fn update(&mut self, keys: &[f64]) {
        let n = self.core.dim;
        let nf = n as f64;
        let p = &self.params;
        let order = ranking(keys);

        let mut y_w = DVector::<f64>::zeros(n);
        for (w, &k) in p.weights.iter().zip(&order[..p.mu]) {
            y_w += DVector::from_column_slice(&self.pending_y[k]) * *w;
        }
        for (m, dy) in self.mean.iter_mut().zip(y_w.iter()) {
            *m += self.sigma * dy;
        }

        let basis = DMatrix::from_column_slice(n, n, &self.basis);
        let mut bt_yw = basis.transpose() * &y_w;
        for (v, d) in bt_yw.iter_mut().zip(&self.scales) {
            *v /= d;
        }
        let c_inv_sqrt_yw = &basis * bt_yw;
        let ps_coef = (p.c_sigma * (2.0 - p.c_sigma) * p.mu_eff).sqrt();
        let mut p_sigma = DVector::from_column_slice(&self.p_sigma);
        p_sigma = p_sigma * (1.0 - p.c_sigma) + c_inv_sqrt_yw * ps_coef;
        let ps_norm = p_sigma.norm();

        // The core already counts this generation.
        let g = self.core.generation as f64;
        let h_sigma = ps_norm / (1.0 - (1.0 - p.c_sigma).powf(2.0 * g)).sqrt()
            < (1.4 + 2.0 / (nf + 1.0)) * p.chi_n;
        let h = if h_sigma { 1.0 } else { 0.0 };
        let pc_coef = h * (p.c_c * (2.0 - p.c_c) * p.mu_eff).sqrt();
        let mut p_c = DVector::from_column_slice(&self.p_c);
        p_c = p_c * (1.0 - p.c_c) + &y_w * pc_coef;

        let delta = (1.0 - h) * p.c_c * (2.0 - p.c_c);
        let mut cov = DMatrix::from_column_slice(n, n, &self.cov);
        cov *= 1.0 + p.c_1 * delta - p.c_1 - p.c_mu;
        cov += &p_c * p_c.transpose() * p.c_1;
        for (w, &k) in p.weights.iter().zip(&order[..p.mu]) {
            let y = DVector::from_column_slice(&self.pending_y[k]);
            cov += &y * y.transpose() * (p.c_mu * w);
        }
        let cov = (&cov + cov.transpose()) * 0.5;

        self.sigma *= ((p.c_sigma / p.d_sigma) * (ps_norm / p.chi_n - 1.0)).exp();
        self.p_sigma = p_sigma.iter().copied().collect();
        self.p_c = p_c.iter().copied().collect();
        self.cov = cov.as_slice().to_vec();
    }

    /// Recomputes B and D; returns the condition number of C, or `None` on a
    /// numerical failure (B and D are then left unchanged).
    fn decompose(&mut self) -> Option<f64> {
        let n = self.core.dim;
        if !self.cov.iter().all(|v| v.is_finite()) {
            return None;
        }
        let cov = DMatrix::from_column_slice(n, n, &self.cov);
        let eig = SymmetricEigen::try_new(cov, f64::EPSILON, 1000 * n.max(10))?;
        let max = eig.eigenvalues.max();
        if !(max.is_finite() && max > 0.0) {
            return None;
        }
        let floor = max * f64::EPSILON * f64::EPSILON;
        let min = eig.eigenvalues.min().max(floor);
        self.scales = eig
            .eigenvalues
            .iter()
            .map(|&l| l.max(floor).sqrt())
            .collect();
        self.basis = eig.eigenvectors.as_slice().to_vec();
        Some(max / min)
    }

    fn check_stop(&mut self, keys: &[f64], condition: Option<f64>) -> Option<StopReason> {
        let n = self.core.dim;
        let Some(condition) = condition.filter(|_| self.sigma.is_finite() && self.sigma > 0.0)
        else {
            return Some(StopReason::NumericalFailure);
        };
        if self.core.generation >= self.config.generations {
            return Some(StopReason::MaxGenerations);
        }
        let narrow = (0..n).all(|i| {
            self.sigma * self.cov[i * n + i].sqrt() < self.config.tol_x
                && self.sigma * self.p_c[i].abs() < self.config.tol_x
        });
        if narrow {
            return Some(StopReason::StepTolerance);
        }
        let span = |v: &[f64]| {
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                });
            hi - lo
        };
        if self.recent_best.len() == self.params.tol_fun_window
            && keys.iter().all(|k| k.is_finite())
            && span(&self.recent_best) < self.config.tol_fun
            && span(keys) < self.config.tol_fun
        {
            return Some(StopReason::FunctionTolerance);
        }
        if condition > self.config.max_condition {
            return Some(StopReason::IllConditioned);
        }
        None
    }
}

impl Algorithm for CmaEs {
    type Config = CmaEsConfig;

    /// A CMA-ES for `dim` variables with mean `initial` (default the centre).
    fn new(
        config: CmaEsConfig,
        dim: usize,
        seed: u64,
        initial: Option<&[f64]>,
    ) -> Result<Self, OptimError> {
        config.validate(dim)?;
        let lambda = config.lambda(dim);
        let identity = DMatrix::<f64>::identity(dim, dim);
        let mut opt = Self {
            lambda,
            mean: initial.map_or_else(|| vec![0.5; dim], <[f64]>::to_vec),
            sigma: config.sigma0,
            cov: identity.as_slice().to_vec(),
            basis: identity.as_slice().to_vec(),
            scales: vec![1.0; dim],
            p_sigma: vec![0.0; dim],
            p_c: vec![0.0; dim],
            pending_y: Vec::new(),
            recent_best: Vec::new(),
            core: Core::new(dim, seed, Vec::new()),
            params: Params::new(dim, lambda),
            config,
        };
        opt.sample();
        Ok(opt)
    }

    fn advance(&mut self, _told: Vec<Vec<f64>>, fitness: &[f64]) {
        let keys = self.penalised_keys(fitness);
        self.update(&keys);
        let condition = self.decompose();
        let gen_best = keys.iter().copied().fold(f64::INFINITY, f64::min);
        self.recent_best.push(gen_best);
        if self.recent_best.len() > self.params.tol_fun_window {
            self.recent_best.remove(0);
        }
        self.core.stop = self.check_stop(&keys, condition);
        self.sample();
    }

    fn validate_restored(&mut self) -> Result<(), OptimError> {
        let n = self.core.dim;
        self.config
            .validate(n)
            .map_err(|e| OptimError::InvalidState(e.to_string()))?;
        require_state(
            self.lambda == self.config.lambda(n),
            "cmaes population differs from the configuration",
        )?;
        require_state(
            self.mean.len() == n
                && self.cov.len() == n * n
                && self.basis.len() == n * n
                && self.scales.len() == n
                && self.p_sigma.len() == n
                && self.p_c.len() == n
                && self.pending_y.len() == self.lambda
                && self.pending_y.iter().all(|y| y.len() == n),
            "cmaes state vectors have the wrong sizes",
        )?;
        self.params = Params::new(n, self.lambda);
        require_state(
            self.recent_best.len() <= self.params.tol_fun_window,
            "cmaes fitness history too long",
        )?;
        self.core.validate(self.lambda, "cmaes")
    }
}

exact_via_json!(CmaEsConfig);

impl Kind for CmaEsConfig {
    type Optimizer = CmaEs;

    fn population_size(&self, dim: usize) -> usize {
        self.lambda(dim)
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
    use super::super::testfns::{OPTIMUM, ackley, max_distance, rosenbrock, solve, sphere};
    use super::super::{OptimizerConfig, minimize};
    use super::*;

    fn run(
        config: CmaEsConfig,
        dim: usize,
        seed: u64,
        f: fn(&[f64]) -> f64,
    ) -> (Vec<f64>, f64, usize) {
        solve(OptimizerConfig::CmaEs(config), dim, seed, f)
    }

    #[test]
    fn strategy_parameters_match_the_tutorial() {
        let p = Params::new(8, CmaEsConfig::default().lambda(8));
        assert_eq!(CmaEsConfig::default().lambda(8), 10);
        assert_eq!(p.mu, 5);
        assert!((p.weights.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert!(p.weights.windows(2).all(|w| w[0] > w[1]));
        assert!(p.mu_eff > 3.0 && p.mu_eff < 4.0, "{}", p.mu_eff);
        assert!(p.c_1 + p.c_mu <= 1.0);
        assert!((p.chi_n - 2.7421).abs() < 1e-4, "{}", p.chi_n);
    }

    #[test]
    fn finds_sphere_minimum_in_5d() {
        // Budget: 250 generations × 8 = 2 000 evaluations.
        let cfg = CmaEsConfig {
            generations: 250,
            ..CmaEsConfig::default()
        };
        for seed in [1, 2] {
            let (x, f, evals) = run(cfg.clone(), 5, seed, sphere);
            assert!(f < 1e-10, "seed {seed}: f = {f}");
            assert!(max_distance(&x) < 1e-5, "{x:?}");
            assert!(evals <= 2000);
        }
    }

    #[test]
    fn finds_rosenbrock_minimum_in_4d() {
        // Budget: 800 generations × 8 = 6 400 evaluations.
        let cfg = CmaEsConfig {
            generations: 800,
            ..CmaEsConfig::default()
        };
        let (x, f, _) = run(cfg, 4, 3, rosenbrock);
        assert!(f < 1e-8, "f = {f}");
        assert!(max_distance(&x) < 1e-3, "{x:?}");
    }

    #[test]
    fn larger_population_solves_ackley() {
        let cfg = CmaEsConfig {
            population: Some(40),
            generations: 300,
            ..CmaEsConfig::default()
        };
        let (x, f, _) = run(cfg, 4, 1, ackley);
        assert!(f < 1e-6, "f = {f}");
        assert!(max_distance(&x) < 1e-6, "{x:?}");
    }

    #[test]
    fn optimum_on_the_bound_is_reached_by_the_penalty() {
        // Minimum at the corner x = 0 and at x = 1 in the other coordinate.
        fn corner(x: &[f64]) -> f64 {
            (x[0] + 0.5).powi(2) + (x[1] - 1.5).powi(2)
        }
        let cfg = CmaEsConfig {
            generations: 200,
            ..CmaEsConfig::default()
        };
        let mut opt = OptimizerConfig::CmaEs(cfg).build(2, 4, None).unwrap();
        let (x, _) = minimize(opt.as_mut(), |c| c.iter().map(|x| corner(x)).collect())
            .unwrap()
            .unwrap();
        assert!(x[0] < 1e-6 && x[1] > 1.0 - 1e-6, "{x:?}");
        let mut state = opt.state();
        state.as_object_mut().unwrap().remove("kind");
        let mean: Vec<f64> = serde_json::from_value::<CmaEs>(state).unwrap().mean;
        assert!(mean[0] > -0.2 && mean[1] < 1.2, "mean drifted: {mean:?}");
    }

    #[test]
    fn initial_point_is_the_mean_and_tolerance_stops_early() {
        let init = [OPTIMUM; 3];
        let mut opt = OptimizerConfig::CmaEs(CmaEsConfig {
            sigma0: 0.01,
            generations: 10_000,
            ..CmaEsConfig::default()
        })
        .build(3, 1, Some(&init))
        .unwrap();
        let c = opt.ask();
        let centre: Vec<f64> = (0..3)
            .map(|i| c.iter().map(|x| x[i]).sum::<f64>() / c.len() as f64)
            .collect();
        assert!(max_distance(&centre) < 0.03, "{centre:?}");
        minimize(opt.as_mut(), |c| c.iter().map(|x| sphere(x)).collect()).unwrap();
        assert!(
            matches!(
                opt.stop_reason(),
                Some(StopReason::FunctionTolerance | StopReason::StepTolerance)
            ),
            "{:?}",
            opt.stop_reason()
        );
        assert!(opt.generation() < 10_000);
    }
}
