//! The air an agent flies in: a mean wind and Dryden turbulence in the
//! low-altitude form of MIL-F-8785C (§3.7.2) and MIL-HDBK-1797
//! (Appendix A, "Atmospheric disturbances"), one independent realisation
//! per agent. The air velocity becomes a force through the drag model of
//! [`super::drag`].
//!
//! # Intensities and scale lengths
//!
//! With the altitude h in **feet** inside the formulas and W20 the wind
//! speed at 20 ft ([`low_altitude_scales`]):
//!
//! ```text
//! σ_w = 0.1·W20            σ_u/σ_w = σ_v/σ_w = 1/(0.177 + 0.000823 h)^0.4
//! L_w = h                  L_u = L_v = h/(0.177 + 0.000823 h)^1.2
//! ```
//!
//! The form holds for 10 ft ≤ h ≤ 1000 ft; h is clamped to that range
//! ([`H_MIN_FT`], [`H_MAX_FT`]): below 3.05 m the scales of 3.05 m, above
//! 304.8 m those of 304.8 m (where this form meets the medium-altitude one:
//! isotropic, L = 1000 ft).
//!
//! # Forming filters
//!
//! The spec's transfer functions, with V the airspeed and T = L/V:
//!
//! ```text
//! H_u(s) = σ_u √(2 L_u/(π V)) · 1/(1 + T_u s)
//! H_v(s) = σ_v √(L_v/(π V)) · (1 + √3 T_v s)/(1 + T_v s)²     (H_w alike with L_w, σ_w)
//! ```
//!
//! whose outputs have the autocorrelations
//! `R_u(τ) = σ_u² e^{−|τ|/T_u}` and
//! `R_v(τ) = σ_v² e^{−|τ|/T_v} (1 − |τ|/(2 T_v))` ([`autocorrelation`]).
//!
//! **Discretisation: exact.** Each filter is a linear system driven by
//! white noise; over one step dt its state moves by the matrix exponential
//! and a Gaussian increment with the integrated covariance, so the sampled
//! gusts have exactly the continuous autocorrelations at every lag that is
//! a whole number of steps, whatever dt/T ([`FirstOrder`],
//! [`SecondOrder`]). The states are scaled so that their stationary
//! covariance does not depend on T: when V or h changes from one step to
//! the next the state stays in its stationary distribution, and σ scales
//! the output. The filters start in their stationary distribution (the
//! gust is stationary from t = 0).
//!
//! **Airspeed.** V is `|v − w_mean|`, the agent's inertial velocity
//! relative to the mean wind, at the start of each step, or a fixed
//! reference speed (`airspeed`), and at least `min_airspeed`: a hovering
//! quadrotor in calm air has V → 0, where the frozen-field picture of the
//! spec (the vehicle flies through a frozen gust field at V) gives
//! correlation times L/V → ∞; the floor keeps the gust a stationary
//! process of the same σ with the correlation times of that speed.
//!
//! **Frames.** u is along the mean wind's horizontal direction (world x
//! when the mean wind has no horizontal part), v horizontal and
//! perpendicular to it, w vertical (positive down, as the world z axis);
//! the gust is rotated from this mean-wind frame to the world frame.
//!
//! **Timing.** The gust is sampled at the start of each integration step
//! and held over the step (every stage of RK4 or Dormand–Prince sees the
//! same air velocity); the drag it makes is evaluated at every stage.
//!
//! **Randomness.** Unit white noise from the agent's own stream
//! ([`crate::rng::Stream::keyed`]`(seed, "turbulence", id)`), five normal
//! deviates per step in a fixed order (u, then v's two, then w's two), so
//! the gusts do not depend on the thread count or on the other agents.
//!
//! ## References
//!
//! - MIL-F-8785C, *Flying Qualities of Piloted Airplanes*, 1980, §3.7.2.
//! - MIL-HDBK-1797, *Flying Qualities of Piloted Aircraft*, 1997, App. A.
//! - D. McLean, *Automatic Flight Control Systems*, 1990, §2.6 (state-space
//!   forms of the Dryden filters).

use crate::rng::{Normals, Stream};
use serde::{Deserialize, Serialize};

/// One foot [m].
pub const FOOT: f64 = 0.3048;
/// Lowest altitude of the low-altitude form [ft].
pub const H_MIN_FT: f64 = 10.0;
/// Highest altitude of the low-altitude form [ft].
pub const H_MAX_FT: f64 = 1000.0;

/// √(3/2): weight of the first scaled state in a second-order filter's output.
const OUT1: f64 = 1.224_744_871_391_589;
/// (1 − √3)/2: weight of the second.
const OUT2: f64 = -0.366_025_403_784_438_6;

/// The gust model (the only one so far: `"dryden"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GustModel {
    /// Dryden, MIL-F-8785C low-altitude form.
    #[default]
    Dryden,
}

/// Dryden turbulence intensities and scale lengths along the mean-wind
/// axes u, v, w.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrydenScales {
    /// σ_u, σ_v, σ_w [m/s].
    pub sigma: [f64; 3],
    /// L_u, L_v, L_w [m].
    pub length: [f64; 3],
}

/// The low-altitude intensities and scale lengths (module documentation)
/// for W20 = `w20` [m/s] at `altitude` [m], clamped to 10–1000 ft.
pub fn low_altitude_scales(w20: f64, altitude: f64) -> DrydenScales {
    let h = (altitude / FOOT).clamp(H_MIN_FT, H_MAX_FT);
    let z = 0.177 + 0.000823 * h;
    let z02 = z.powf(0.2);
    let sigma_w = 0.1 * w20;
    let sigma_uv = sigma_w / (z02 * z02); // z^0.4
    let l_uv = h / (z * z02) * FOOT; // z^1.2
    DrydenScales {
        sigma: [sigma_uv, sigma_uv, sigma_w],
        length: [l_uv, l_uv, h * FOOT],
    }
}

/// The normalised autocorrelation ρ(τ) = R(τ)/σ² of the Dryden
/// longitudinal (`axis = 0`: e^{−τ/T}) or transverse (`1`, `2`:
/// e^{−τ/T}(1 − τ/(2T))) gust at lag `tau` [s], T = L/V.
pub fn autocorrelation(axis: usize, tau: f64, t: f64) -> f64 {
    let a = tau.abs() / t;
    let e = (-a).exp();
    if axis == 0 { e } else { e * (1.0 - 0.5 * a) }
}

/// `(f0, f1, f2)` with `f_n(x) = e^{−x} Σ_{k>n} x^k/k!`, i.e. `1 − e^{−x}`,
/// `1 − e^{−x}(1 + x)`, `1 − e^{−x}(1 + x + x²/2)`, accurate for small x
/// (the tail series, no cancellation); `emx` is e^{−x}.
fn tails(x: f64, emx: f64) -> (f64, f64, f64) {
    if x >= 1.0 {
        return (
            1.0 - emx,
            1.0 - emx * (1.0 + x),
            1.0 - emx * (1.0 + x + 0.5 * x * x),
        );
    }
    let mut term = x * x * x / 6.0;
    let mut s = 0.0;
    let mut k = 3.0;
    while term > 1e-17 * s || s == 0.0 {
        s += term;
        k += 1.0;
        term *= x / k;
    }
    let t1 = 0.5 * x * x + s;
    (emx * (x + t1), emx * t1, emx * s)
}

/// One exact step of the first-order (longitudinal) filter in its
/// unit-variance state s: `s' = φ s + g n`, φ = e^{−ε}, g = √(1 − φ²),
/// ε = dt/T, n a unit normal deviate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FirstOrder {
    /// φ = e^{−ε}.
    pub phi: f64,
    /// g = √(1 − e^{−2ε}).
    pub gain: f64,
}

impl FirstOrder {
    /// The step for ε = dt/T > 0.
    pub fn new(eps: f64) -> Self {
        let so = SecondOrder::new(eps);
        FirstOrder {
            phi: so.phi,
            gain: so.l11,
        }
    }
}

/// One exact step of the second-order (transverse) filter
/// `(1 + √3 T s)/(1 + T s)²`, realised as two first-order lags in series
/// (x₁' = −x₁/T + n, x₂' = −x₂/T + x₁) and scaled to unit-variance states
/// s₁, s₂ whose stationary correlation is 1/√2 for every T. With ε = dt/T,
/// φ = e^{−ε}:
///
/// ```text
/// s₁' = φ s₁                + l₁₁ n₁
/// s₂' = φ (√2 ε s₁ + s₂)    + l₂₁ n₁ + l₂₂ n₂
/// y   = √(3/2) s₁ + (1 − √3)/2 s₂          (unit variance)
/// ```
///
/// where `l` is the Cholesky factor of the step's noise covariance
/// `Q = [[f₀(2ε), f₁(2ε)/√2], [f₁(2ε)/√2, f₂(2ε)]]` (the integral of
/// e^{As}BBᵀe^{Aᵀs} over the step, in the scaled states).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SecondOrder {
    /// φ = e^{−ε}.
    pub phi: f64,
    /// β = √2 ε.
    pub beta: f64,
    /// Cholesky factor of the step noise: l₁₁.
    pub l11: f64,
    /// l₂₁.
    pub l21: f64,
    /// l₂₂.
    pub l22: f64,
}

impl SecondOrder {
    /// The step for ε = dt/T > 0.
    pub fn new(eps: f64) -> Self {
        let phi = crate::math::exp(-eps);
        let x = 2.0 * eps;
        let (f0, f1, f2) = tails(x, phi * phi);
        let l11 = f0.sqrt();
        let l21 = f1 * std::f64::consts::FRAC_1_SQRT_2 / l11;
        let l22 = (f2 - l21 * l21).max(0.0).sqrt();
        SecondOrder {
            phi,
            beta: std::f64::consts::SQRT_2 * eps,
            l11,
            l21,
            l22,
        }
    }

    /// One step of the scaled state `s` with unit normal deviates `n1`, `n2`.
    #[inline]
    pub fn advance(&self, s: [f64; 2], n1: f64, n2: f64) -> [f64; 2] {
        [
            self.phi * s[0] + self.l11 * n1,
            self.phi * (self.beta * s[0] + s[1]) + self.l21 * n1 + self.l22 * n2,
        ]
    }

    /// The unit-variance output of the scaled state `s`.
    #[inline]
    pub fn output(s: [f64; 2]) -> f64 {
        OUT1 * s[0] + OUT2 * s[1]
    }
}

/// Validated Dryden turbulence of one agent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrydenParams {
    /// Wind speed at 20 ft, W20 [m/s]; σ_w = 0.1·W20.
    pub w20: f64,
    /// Fixed airspeed V of the forming filters [m/s]; `None`: the agent's
    /// speed relative to the mean wind at each step.
    pub airspeed: Option<f64>,
    /// Least airspeed of the forming filters [m/s] (> 0).
    pub min_airspeed: f64,
}

/// The validated `[wind]` of one agent: the mean wind and, optionally,
/// Dryden turbulence on top of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirSpec {
    /// Mean wind, inertial frame (z down) [m/s]: the air's velocity.
    pub mean: [f64; 3],
    /// Turbulence (`None`: the mean wind alone).
    pub dryden: Option<DrydenParams>,
}

/// The Dryden gust of one agent: five scaled filter states (u; v₁, v₂;
/// w₁, w₂), the agent's noise and the coefficients of the last step's V
/// and h (recomputed only when they change).
pub struct Dryden {
    params: DrydenParams,
    dt: f64,
    /// (sin χ, cos χ) of the mean wind's heading χ.
    heading: (f64, f64),
    u: f64,
    v: [f64; 2],
    w: [f64; 2],
    normals: Normals,
    /// Bits of the (V, h [ft]) the coefficients below are for.
    key: (u64, u64),
    scales: DrydenScales,
    uv: SecondOrder,
    wz: SecondOrder,
}

impl Dryden {
    /// The gust of an agent under `params` with mean wind `mean`, for
    /// steps of `dt`, driven by `stream`; the states start in their
    /// stationary distribution.
    pub fn new(params: DrydenParams, mean: [f64; 3], dt: f64, stream: Stream) -> Self {
        let mut normals = Normals::new(stream);
        let u = normals.draw();
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let mut stationary = || {
            let n1 = normals.draw();
            let n2 = normals.draw();
            [n1, c * n1 + c * n2]
        };
        let v = stationary();
        let w = stationary();
        let horizontal = mean[0].hypot(mean[1]);
        let heading = if horizontal > 0.0 {
            (mean[1] / horizontal, mean[0] / horizontal)
        } else {
            (0.0, 1.0)
        };
        let unit = SecondOrder::new(1.0);
        Dryden {
            params,
            dt,
            heading,
            u,
            v,
            w,
            normals,
            key: (f64::NAN.to_bits(), f64::NAN.to_bits()),
            scales: low_altitude_scales(params.w20, 0.0),
            uv: unit,
            wz: unit,
        }
    }

    /// The filters' airspeed for an agent moving at `velocity` (inertial)
    /// through the mean wind `mean`: the fixed `airspeed` or
    /// |velocity − mean|, at least `min_airspeed`.
    #[inline]
    pub fn airspeed(&self, velocity: [f64; 3], mean: [f64; 3]) -> f64 {
        let v = match self.params.airspeed {
            Some(v) => v,
            None => {
                let d = [
                    velocity[0] - mean[0],
                    velocity[1] - mean[1],
                    velocity[2] - mean[2],
                ];
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
            }
        };
        v.max(self.params.min_airspeed)
    }

    /// The gust [m/s] in the world frame for the step about to be taken
    /// (airspeed `v`, altitude `altitude` [m] at its start), then the
    /// filters advanced over the step.
    #[inline]
    pub fn step(&mut self, v: f64, altitude: f64) -> [f64; 3] {
        let h = (altitude / FOOT).clamp(H_MIN_FT, H_MAX_FT);
        let key = (v.to_bits(), h.to_bits());
        if key != self.key {
            if key.1 != self.key.1 {
                self.scales = low_altitude_scales(self.params.w20, h * FOOT);
            }
            let l = self.scales.length;
            self.uv = SecondOrder::new(v * self.dt / l[0]);
            self.wz = SecondOrder::new(v * self.dt / l[2]);
            self.key = key;
        }
        let sig = self.scales.sigma;
        let gu = sig[0] * self.u;
        let gv = sig[1] * SecondOrder::output(self.v);
        let gw = sig[2] * SecondOrder::output(self.w);
        // The order of the draws is fixed: u, v (two), w (two).
        let n = &mut self.normals;
        let nu = n.draw();
        self.u = self.uv.phi * self.u + self.uv.l11 * nu;
        let (a, b) = (n.draw(), n.draw());
        self.v = self.uv.advance(self.v, a, b);
        let (a, b) = (n.draw(), n.draw());
        self.w = self.wz.advance(self.w, a, b);
        let (s, c) = self.heading;
        [c * gu - s * gv, s * gu + c * gv, gw]
    }
}

/// The air of one agent at run time: the mean wind and its gust.
pub struct Air {
    mean: [f64; 3],
    dryden: Option<Dryden>,
}

impl Air {
    /// The air of `spec` for steps of `dt`, its gust driven by `stream`.
    pub fn new(spec: &AirSpec, dt: f64, stream: impl FnOnce() -> Stream) -> Self {
        Air {
            mean: spec.mean,
            dryden: spec.dryden.map(|p| Dryden::new(p, spec.mean, dt, stream())),
        }
    }

    /// Still air.
    pub fn still() -> Self {
        Air {
            mean: [0.0; 3],
            dryden: None,
        }
    }

    /// The air velocity [m/s] (world frame) held over the step from a
    /// state with inertial velocity `velocity` at `altitude`: mean wind
    /// plus gust; the gust filters advance one step.
    #[inline]
    pub fn velocity_for_step(&mut self, velocity: [f64; 3], altitude: f64) -> [f64; 3] {
        let m = self.mean;
        match &mut self.dryden {
            None => m,
            Some(d) => {
                let v = d.airspeed(velocity, m);
                let g = d.step(v, altitude);
                [m[0] + g[0], m[1] + g[1], m[2] + g[2]]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_of_the_low_altitude_form() {
        // At 1000 ft the form is isotropic: L = 1000 ft, σ_u = σ_w.
        let s = low_altitude_scales(10.0, 1000.0 * FOOT);
        assert!((s.length[0] - 1000.0 * FOOT).abs() < 1e-9, "{s:?}");
        assert!((s.length[2] - 1000.0 * FOOT).abs() < 1e-9);
        assert!((s.sigma[0] - 1.0).abs() < 1e-12 && s.sigma[2] == 1.0);
        // At 10 ft (and below: clamped): 0.177 + 0.00823 = 0.18523,
        // 10/0.18523^1.2 = 75.6391 ft, 0.18523^0.4 = 0.509 430 (worked
        // out separately).
        for h in [0.0, 1.0, 10.0 * FOOT] {
            let s = low_altitude_scales(5.0, h);
            assert!((s.length[2] - 3.048).abs() < 1e-12, "{s:?}");
            assert!((s.length[0] / FOOT - 75.6391).abs() < 1e-4, "{s:?}");
            assert!((s.sigma[2] - 0.5).abs() < 1e-15);
            assert!((s.sigma[0] - 0.5 / 0.509_430).abs() < 1e-6, "{s:?}");
            assert_eq!(s.sigma[0], s.sigma[1]);
            assert_eq!(s.length[0], s.length[1]);
        }
        // At 500 ft: 0.5885; L_u = 500/0.5885^1.2 = 944.657 ft,
        // σ_u/σ_w = 1/0.5885^0.4 = 1/0.808 907.
        let s = low_altitude_scales(1.0, 500.0 * FOOT);
        assert!((s.length[0] / FOOT - 944.657).abs() < 1e-3, "{s:?}");
        assert!((s.length[2] / FOOT - 500.0).abs() < 1e-9, "{s:?}");
        assert!((s.sigma[0] * 0.808_907 - 0.1).abs() < 1e-7, "{s:?}");
        // Above 1000 ft: clamped.
        assert_eq!(
            low_altitude_scales(5.0, 2000.0),
            low_altitude_scales(5.0, 1000.0 * FOOT)
        );
    }

    #[test]
    fn tails_match_the_direct_formulas_and_the_series() {
        for &x in &[1e-12_f64, 1e-6, 1e-3, 0.1, 0.5, 0.999, 1.0, 3.0, 40.0] {
            let emx = (-x).exp();
            let (f0, f1, f2) = tails(x, emx);
            // Direct forms where they have no cancellation worth speaking of.
            if x >= 0.1 {
                assert!((f0 - (1.0 - emx)).abs() < 1e-15, "{x}");
                assert!((f1 - (1.0 - emx * (1.0 + x))).abs() < 1e-15, "{x}");
                assert!(
                    (f2 - (1.0 - emx * (1.0 + x + x * x / 2.0))).abs() < 1e-15,
                    "{x}"
                );
            } else {
                // Leading terms of the series.
                assert!((f0 / (-(-x).exp_m1()) - 1.0).abs() < 1e-14, "{x}");
                let tol = x * x + 1e-14;
                assert!(
                    (f1 / (x * x / 2.0 * (1.0 - 2.0 * x / 3.0)) - 1.0).abs() < tol,
                    "{x}"
                );
                assert!(
                    (f2 / (x * x * x / 6.0 * (1.0 - 3.0 * x / 4.0)) - 1.0).abs() < tol,
                    "{x}"
                );
            }
        }
    }

    #[test]
    fn the_step_keeps_the_stationary_covariance() {
        // P = Φ P Φᵀ + Q with P = [[1, 1/√2], [1/√2, 1]] for every ε: the
        // discretisation is exact (an Euler step would not be).
        let c = std::f64::consts::FRAC_1_SQRT_2;
        for &eps in &[1e-9, 1e-5, 1e-3, 0.2, 0.49, 0.51, 2.0, 10.0] {
            let s = SecondOrder::new(eps);
            let (p, b) = (s.phi, s.beta);
            // Φ = φ [[1, 0], [β, 1]].
            let q11 = s.l11 * s.l11;
            let q12 = s.l11 * s.l21;
            let q22 = s.l21 * s.l21 + s.l22 * s.l22;
            let p11 = p * p + q11;
            let p12 = p * p * (b + c) + q12;
            let p22 = p * p * (b * b + 2.0 * b * c + 1.0) + q22;
            assert!((p11 - 1.0).abs() < 1e-14, "ε {eps}: {p11}");
            assert!((p12 - c).abs() < 1e-14, "ε {eps}: {p12}");
            assert!((p22 - 1.0).abs() < 1e-14, "ε {eps}: {p22}");
            // The output has unit variance.
            let var = OUT1 * OUT1 + OUT2 * OUT2 + 2.0 * OUT1 * OUT2 * c;
            assert!((var - 1.0).abs() < 1e-15);
        }
    }

    /// The lag-k autocorrelation of the exact step, propagated from the
    /// stationary covariance: E[y_k y_0] = C Φ^k P Cᵀ.
    #[test]
    fn the_step_reproduces_the_transverse_autocorrelation() {
        let c = std::f64::consts::FRAC_1_SQRT_2;
        for &eps in &[0.01, 0.3, 1.5] {
            let s = SecondOrder::new(eps);
            // Columns of P, propagated k steps by Φ (noise-free part).
            let mut col = [[1.0, c], [c, 1.0]];
            for k in 1..=20 {
                for v in &mut col {
                    *v = s.advance(*v, 0.0, 0.0);
                }
                // y_k = C x_k; E[y_k y_0] = C (Φ^k P) Cᵀ.
                let r = OUT1 * SecondOrder::output([col[0][0], col[0][1]])
                    + OUT2 * SecondOrder::output([col[1][0], col[1][1]]);
                let want = autocorrelation(2, k as f64 * eps, 1.0);
                assert!((r - want).abs() < 1e-13, "ε {eps}, lag {k}: {r} vs {want}");
            }
        }
    }
}
