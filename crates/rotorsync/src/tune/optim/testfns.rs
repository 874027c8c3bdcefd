//! Classic benchmark functions mapped onto the unit cube, for testing the
//! optimizers.
//!
//! Each function maps `x ∈ [0,1]^n` affinely to `z = s·(x − 0.3)` (plus the
//! usual optimum for Rosenbrock), so its global minimum, 0, lies at
//! [`OPTIMUM`] in every coordinate, and the cube covers a domain of the
//! customary width.

/// Coordinate of the global minimiser of every function in this module.
pub const OPTIMUM: f64 = 0.3;

/// Sphere `Σ zᵢ²`, `z = 10·(x − 0.3)` (domain width 10: z ∈ [−3, 7]).
pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| (10.0 * (v - OPTIMUM)).powi(2)).sum()
}

/// Rosenbrock `Σ 100·(z_{i+1} − zᵢ²)² + (1 − zᵢ)²`, `z = 1 + 4.096·(x − 0.3)`
/// (the customary width of [−2.048, 2.048]; z ∈ [−0.23, 3.87], minimum at z = 1).
/// Returns 0 for fewer than two variables.
pub fn rosenbrock(x: &[f64]) -> f64 {
    let z: Vec<f64> = x.iter().map(|v| 1.0 + 4.096 * (v - OPTIMUM)).collect();
    z.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Rastrigin `10 n + Σ (zᵢ² − 10 cos 2π zᵢ)`, `z = 10.24·(x − 0.3)` (the
/// customary width of [−5.12, 5.12]; local minima near every integer z).
pub fn rastrigin(x: &[f64]) -> f64 {
    x.iter()
        .map(|v| {
            let z = 10.24 * (v - OPTIMUM);
            z * z - 10.0 * (std::f64::consts::TAU * z).cos() + 10.0
        })
        .sum()
}

/// Ackley `−20 exp(−0.2 √(mean z²)) − exp(mean cos 2πz) + 20 + e`,
/// `z = 10·(x − 0.3)` (domain width 10: z ∈ [−3, 7]). Returns 0 for no variables.
pub fn ackley(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let n = x.len() as f64;
    let (sq, cos) = x.iter().fold((0.0, 0.0), |(sq, cos), v| {
        let z = 10.0 * (v - OPTIMUM);
        (sq + z * z, cos + (std::f64::consts::TAU * z).cos())
    });
    let value =
        -20.0 * (-0.2 * (sq / n).sqrt()).exp() - (cos / n).exp() + 20.0 + std::f64::consts::E;
    value.max(0.0)
}

/// Largest distance of a coordinate of `x` from [`OPTIMUM`].
pub fn max_distance(x: &[f64]) -> f64 {
    x.iter().map(|v| (v - OPTIMUM).abs()).fold(0.0, f64::max)
}

/// Minimises `f` with `config` to the end: the best point, its value and
/// the number of evaluations.
#[cfg(test)]
pub(crate) fn solve(
    config: super::OptimizerConfig,
    dim: usize,
    seed: u64,
    f: fn(&[f64]) -> f64,
) -> (Vec<f64>, f64, usize) {
    let mut opt = config.build(dim, seed, None).unwrap();
    let (x, fx) = super::minimize(opt.as_mut(), |c| c.iter().map(|x| f(x)).collect())
        .unwrap()
        .unwrap();
    (x, fx, opt.evaluations())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_is_zero_at_the_optimum_and_positive_elsewhere() {
        let fns: [fn(&[f64]) -> f64; 4] = [sphere, rosenbrock, rastrigin, ackley];
        for f in fns {
            assert!(f(&[OPTIMUM; 4]).abs() < 1e-12);
            for x in [
                [0.0; 4],
                [1.0; 4],
                [0.31, 0.3, 0.29, 0.5],
                [0.5, 0.1, 0.9, 0.3],
            ] {
                assert!(f(&x) > 1e-6, "{x:?}");
            }
        }
        assert!((sphere(&[0.4, 0.3]) - 1.0).abs() < 1e-12);
        // Rastrigin's nearest local minimum, one unit of z away, is near 1.
        let local = rastrigin(&[OPTIMUM + 1.0 / 10.24, OPTIMUM]);
        assert!((local - 1.0).abs() < 1e-9, "{local}");
    }
}
