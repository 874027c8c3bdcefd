//! Third-order linear extended state observer (LESO), Eq. (18) with ρ = 2,
//! discretised exactly over one control period.
//!
//! Continuous model, with `e = y − z1`:
//!
//! ```text
//! ż1 = z2 + β1·e
//! ż2 = z3 + β2·e + b̂·U
//! ż3 = β3·e
//! ```
//!
//! `z1`, `z2` estimate the output and its rate and `z3` the lumped
//! ("total") disturbance `ÿ − b̂·U`. Between two samples the input `U` is held
//! and the measurement is taken to move linearly from `y_k` to `y_{k+1}`
//! (first-order hold). The observer is linear, so one period is advanced
//! exactly: `z_{k+1} = Φ·z_k + Γu·U + Γ0·y_k + Γ1·y_{k+1}`, with `Φ`, `Γ`
//! computed once from the exponential of an augmented matrix.

use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

use super::iadrc::{ControlError, check_finite, check_positive};

/// How the observer gains β of Eq. (18) follow from the bandwidth ω0.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LesoGains {
    /// Bandwidth parameterisation `β = (3ω0, 3ω0², ω0³)`: all three observer
    /// poles at `−ω0` (the resolution used by rotorsync).
    #[default]
    Bandwidth,
    /// As printed in Section 3.2.1, `βᵢ = cᵢ·ω0`, dimensionally inconsistent
    /// (kept to show why it fails: poles far from `−ω0`).
    Printed {
        /// The constants `c1, c2, c3` (default `[3, 3, 1]`).
        #[serde(default = "default_printed_c")]
        c: [f64; 3],
    },
}

fn default_printed_c() -> [f64; 3] {
    [3.0, 3.0, 1.0]
}

impl LesoGains {
    /// The printed variant with its default constants `c = [3, 3, 1]`.
    pub fn printed() -> Self {
        Self::Printed {
            c: default_printed_c(),
        }
    }

    /// The observer gains `[β1, β2, β3]` for bandwidth `omega0` (rad/s).
    pub fn betas(&self, omega0: f64) -> [f64; 3] {
        match *self {
            Self::Bandwidth => [
                3.0 * omega0,
                3.0 * omega0 * omega0,
                omega0 * omega0 * omega0,
            ],
            Self::Printed { c } => [c[0] * omega0, c[1] * omega0, c[2] * omega0],
        }
    }
}

/// What the tabulated `b0` of Table 3 means for the observer and for the
/// disturbance compensation of Eq. (19).
///
/// With the observer identity `ÿ = b̂·U + z3` (exact once the LESO has
/// converged), both readings give a pure double integrator:
///
/// - [`B0Meaning::Inertia`]: `b̂ = 1/b0`, `U = u0 − b0·z3`, so
///   `ÿ = (u0 − b0·z3)/b0 + z3 = u0/b0`.
/// - [`B0Meaning::InputGain`]: `b̂ = b0`, `U = u0 − z3/b0`, so `ÿ = b0·u0`.
///
/// For a plant `ÿ = U/J + d` the lumped term the LESO estimates is
/// `z3 → U·(1/J − b̂) + d`. The printed `b0` values are 0.3–0.6 × the physical
/// inertia `J`, so only the inertia reading keeps `b̂` within a factor of two of
/// the true input gain `1/J`; the literal reading underestimates it by about
/// 10⁴–10⁵ in the attitude channels and the loop diverges within milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum B0Meaning {
    /// `b0` is an inertia-like estimate (mass or moment of inertia):
    /// `b̂ = 1/b0`, `U = u0 − b0·z3` (Eq. 19 with `b0 → 1/b0`; the default).
    #[default]
    Inertia,
    /// As printed, `b0` is the input gain: `b̂ = b0`, `U = u0 − z3/b0` (Eq. 19).
    InputGain,
}

impl B0Meaning {
    /// The observer input gain `b̂` of Eq. (18) for the tabulated `b0`.
    pub fn observer_gain(self, b0: f64) -> f64 {
        match self {
            Self::Inertia => 1.0 / b0,
            Self::InputGain => b0,
        }
    }

    /// The disturbance-compensated control `U` of Eq. (19) (hot path).
    #[inline]
    pub fn compensate(self, u0: f64, z3: f64, b0: f64) -> f64 {
        match self {
            Self::Inertia => u0 - b0 * z3,
            Self::InputGain => u0 - z3 / b0,
        }
    }
}

/// Third-order linear extended state observer of Eq. (18) (ρ = 2), advanced
/// exactly over a fixed control period `dt` with the input held and the
/// measurement linearly interpolated.
///
/// The interpolation is exact when the output moves linearly between
/// samples; a curving output (`ÿ ≠ 0`) leaves a small bias in `z3`, about
/// −0.2 % of `ÿ` at `ω0·dt = 0.86` (roll channel, 1 ms), shrinking like `dt⁴`.
#[derive(Debug, Clone, PartialEq)]
pub struct Leso {
    omega0: f64,
    b_hat: f64,
    beta: [f64; 3],
    dt: f64,
    /// State transition Φ = e^{F·dt}, F = A − β·C.
    phi: [[f64; 3]; 3],
    /// Response to the held input U.
    gamma_u: [f64; 3],
    /// Response to the measurement at the start of the period.
    gamma_0: [f64; 3],
    /// Response to the measurement at the end of the period.
    gamma_1: [f64; 3],
    z: [f64; 3],
}

impl Leso {
    /// An observer with bandwidth `omega0` (rad/s, > 0), input gain `b_hat`
    /// (≠ 0), gains from `gains`, and control period `dt` (s, > 0); state zero.
    ///
    /// The discretisation: with the scaled state `z̃ = D·z`,
    /// `D = diag(1, 1/ω0, 1/ω0²)` (which makes the bandwidth gains O(ω0) and
    /// the matrix exponential well conditioned), the augmented state
    /// `w = (z̃, U, y, Δ)` with `Δ = y_{k+1} − y_k` obeys, over one period,
    ///
    /// ```text
    /// ẇ = M·w,  M = [ F̃  B̃  L̃  0   ]
    ///                [ 0  0   0   0   ]
    ///                [ 0  0   0  1/dt ]
    ///                [ 0  0   0   0   ]
    /// ```
    ///
    /// (`F̃ = D(A − LC)D⁻¹`, `B̃ = D·(0, b̂, 0)ᵀ`, `L̃ = D·β`), so
    /// `E = e^{M·dt}` gives `z̃_{k+1} = E₁₁z̃ + E₁₂U + E₁₃y_k + E₁₄Δ`, i.e.
    /// `Γ0 = D⁻¹(E₁₃ − E₁₄)` and `Γ1 = D⁻¹E₁₄`, `Φ = D⁻¹E₁₁D`, `Γu = D⁻¹E₁₂`.
    pub fn new(omega0: f64, b_hat: f64, gains: LesoGains, dt: f64) -> Result<Self, ControlError> {
        check_positive("leso.omega0", omega0)?;
        check_finite("leso.b_hat", b_hat)?;
        if b_hat == 0.0 {
            return Err(ControlError::invalid(
                "leso.b_hat",
                b_hat,
                "non-zero and finite",
            ));
        }
        check_positive("leso.dt", dt)?;
        if let LesoGains::Printed { c } = gains {
            for (i, ci) in c.iter().enumerate() {
                check_finite(&format!("leso_gains.printed.c[{i}]"), *ci)?;
            }
        }
        let beta = gains.betas(omega0);
        let d = [1.0, 1.0 / omega0, 1.0 / (omega0 * omega0)];

        // Continuous F = A − β·C (C = [1 0 0]).
        let f = [
            [-beta[0], 1.0, 0.0],
            [-beta[1], 0.0, 1.0],
            [-beta[2], 0.0, 0.0],
        ];
        let b = [0.0, b_hat, 0.0];
        let mut m = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = d[i] * f[i][j] / d[j] * dt;
            }
            m[(i, 3)] = d[i] * b[i] * dt;
            m[(i, 4)] = d[i] * beta[i] * dt;
        }
        m[(4, 5)] = 1.0; // (1/dt)·dt
        let e = m.exp();

        let mut phi = [[0.0; 3]; 3];
        let mut gamma_u = [0.0; 3];
        let mut gamma_0 = [0.0; 3];
        let mut gamma_1 = [0.0; 3];
        for i in 0..3 {
            for j in 0..3 {
                phi[i][j] = e[(i, j)] * d[j] / d[i];
            }
            gamma_u[i] = e[(i, 3)] / d[i];
            gamma_0[i] = (e[(i, 4)] - e[(i, 5)]) / d[i];
            gamma_1[i] = e[(i, 5)] / d[i];
        }
        let all_finite = phi
            .iter()
            .flatten()
            .chain(&gamma_u)
            .chain(&gamma_0)
            .chain(&gamma_1)
            .all(|x| x.is_finite());
        if !all_finite {
            return Err(ControlError::Discretisation { omega0, dt });
        }
        Ok(Self {
            omega0,
            b_hat,
            beta,
            dt,
            phi,
            gamma_u,
            gamma_0,
            gamma_1,
            z: [0.0; 3],
        })
    }

    /// Sets the state `(z1, z2, z3)`.
    pub fn reset(&mut self, z: [f64; 3]) {
        self.z = z;
    }

    /// Advances one control period (hot path): the input `u_held` was applied
    /// over the whole period and the measurement went linearly from `y_prev`
    /// (start of the period) to `y_now` (its end).
    #[inline]
    pub fn advance(&mut self, y_prev: f64, y_now: f64, u_held: f64) {
        let z = self.z;
        let mut next = [0.0; 3];
        for (i, out) in next.iter_mut().enumerate() {
            let p = &self.phi[i];
            *out = p[0] * z[0]
                + p[1] * z[1]
                + p[2] * z[2]
                + self.gamma_u[i] * u_held
                + self.gamma_0[i] * y_prev
                + self.gamma_1[i] * y_now;
        }
        self.z = next;
    }

    /// The estimates `[z1, z2, z3]`: output, output rate, lumped disturbance.
    pub fn z(&self) -> [f64; 3] {
        self.z
    }

    /// The observer gains `[β1, β2, β3]`.
    pub fn beta(&self) -> [f64; 3] {
        self.beta
    }

    /// The bandwidth ω0 (rad/s).
    pub fn omega0(&self) -> f64 {
        self.omega0
    }

    /// The observer input gain `b̂`.
    pub fn b_hat(&self) -> f64 {
        self.b_hat
    }

    /// The control period (s) the discretisation was built for.
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Continuous LESO right-hand side.
    fn rhs(beta: [f64; 3], b_hat: f64, z: [f64; 3], y: f64, u: f64) -> [f64; 3] {
        let e = y - z[0];
        [
            z[1] + beta[0] * e,
            z[2] + beta[1] * e + b_hat * u,
            beta[2] * e,
        ]
    }

    /// Fine classic RK4 over one period with `y` linearly interpolated.
    fn rk4_period(leso: &Leso, z: [f64; 3], y0: f64, y1: f64, u: f64, n: usize) -> [f64; 3] {
        let h = leso.dt() / n as f64;
        let y_at = |t: f64| y0 + (y1 - y0) * t / leso.dt();
        let f = |z: [f64; 3], t: f64| rhs(leso.beta(), leso.b_hat(), z, y_at(t), u);
        let add =
            |a: [f64; 3], b: [f64; 3], s: f64| [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]];
        let mut z = z;
        for k in 0..n {
            let t = k as f64 * h;
            let k1 = f(z, t);
            let k2 = f(add(z, k1, h / 2.0), t + h / 2.0);
            let k3 = f(add(z, k2, h / 2.0), t + h / 2.0);
            let k4 = f(add(z, k3, h), t + h);
            for i in 0..3 {
                z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        z
    }

    fn check_against_rk4(gains: LesoGains, omega0: f64, b_hat: f64, dt: f64) {
        let mut leso = Leso::new(omega0, b_hat, gains, dt).unwrap();
        let z0 = [0.3, -1.2, 4.0];
        leso.reset(z0);
        let mut z_ref = z0;
        let mut y_prev = 0.1;
        for k in 0..20 {
            let t = (k + 1) as f64 * dt;
            let y_now = 0.1 + (7.0 * t).sin() + 0.5 * t;
            let u = 0.02 * (13.0 * t).cos();
            leso.advance(y_prev, y_now, u);
            z_ref = rk4_period(&leso, z_ref, y_prev, y_now, u, 2000);
            let z = leso.z();
            for i in 0..3 {
                let scale = 1.0 + z_ref[i].abs();
                assert!(
                    (z[i] - z_ref[i]).abs() <= 1e-9 * scale,
                    "{gains:?} step {k} z{}: exact {} vs rk4 {}",
                    i + 1,
                    z[i],
                    z_ref[i]
                );
            }
            y_prev = y_now;
        }
    }

    #[test]
    fn exact_discretisation_matches_fine_rk4() {
        check_against_rk4(LesoGains::Bandwidth, 861.36, 1.0 / 0.0041, 1e-3);
        check_against_rk4(LesoGains::Bandwidth, 300.0, 2.0, 1e-3);
        check_against_rk4(LesoGains::Bandwidth, 50.0, -3.0, 5e-3);
        check_against_rk4(LesoGains::printed(), 300.0, 2.0, 1e-3);
    }

    /// Runs the default LESO (roll-like: ω0 = 861.36, b0 = 0.0041 as inertia)
    /// on exact samples of `ÿ = U/J + d` with constant `U`, `d` for 0.2 s and
    /// returns `(z, [y, ẏ, lumped term U·(1/J − b̂) + d], ÿ)` at the end.
    fn open_loop_double_integrator(u: f64, d: f64) -> ([f64; 3], [f64; 3], f64) {
        let j = 0.00855;
        let b_hat = B0Meaning::Inertia.observer_gain(0.0041);
        let dt = 1e-3;
        let mut leso = Leso::new(861.36, b_hat, LesoGains::default(), dt).unwrap();
        let a = u / j + d;
        let y = |t: f64| 0.2 + 0.5 * t + 0.5 * a * t * t;
        leso.reset([y(0.0), 0.0, 0.0]);
        let n = 200;
        for k in 0..n {
            leso.advance(y(k as f64 * dt), y((k + 1) as f64 * dt), u);
        }
        let t = n as f64 * dt;
        (leso.z(), [y(t), 0.5 + a * t, u * (1.0 / j - b_hat) + d], a)
    }

    #[test]
    fn converges_exactly_when_the_output_moves_linearly() {
        // d = −U/J: ÿ = 0, so the first-order hold is exact and z → truth.
        let u = 0.01;
        let (z, truth, a) = open_loop_double_integrator(u, -u / 0.00855);
        assert!(a.abs() < 1e-12);
        for i in 0..3 {
            assert_relative_eq!(z[i], truth[i], max_relative = 1e-9);
        }
    }

    #[test]
    fn converges_on_a_double_integrator_with_constant_input() {
        // A constant ÿ = a ≠ 0: the linear interpolation of the parabola
        // between samples leaves O(a·dt²) offsets in z1 and a small bias in z3
        // (≈ 0.2 % of a at ω0·dt = 0.86).
        let (z, truth, a) = open_loop_double_integrator(0.01, 3.0);
        assert!(
            (z[0] - truth[0]).abs() < 1e-5 * a,
            "z1 {} vs {}",
            z[0],
            truth[0]
        );
        assert!(
            (z[1] - truth[1]).abs() < 1e-3 * a,
            "z2 {} vs {}",
            z[1],
            truth[1]
        );
        assert!(
            (z[2] - truth[2]).abs() < 3e-3 * a,
            "z3 {} vs {}",
            z[2],
            truth[2]
        );
    }

    #[test]
    fn inertia_meaning_turns_the_plant_into_u0_over_b0() {
        // Closed loop: U = u0 − b0·z3 with u0 = b0·(−4·z1 − 4·z2), on
        // ÿ = U/J + d integrated exactly with U held. Then ÿ ≈ u0/b0 although
        // b̂ = 1/b0 is half the true input gain 1/J and d is unknown.
        let (j, d, b0, dt) = (0.00855, -2.0, 0.0041, 1e-3);
        let meaning = B0Meaning::Inertia;
        let mut leso =
            Leso::new(861.36, meaning.observer_gain(b0), LesoGains::Bandwidth, dt).unwrap();
        let (mut y, mut v) = (1.0, 0.0);
        leso.reset([y, v, 0.0]);
        let mut u = 0.0;
        let mut worst: f64 = 0.0;
        for k in 0..6000 {
            let y_prev = y;
            let acc = u / j + d;
            y += v * dt + 0.5 * acc * dt * dt;
            v += acc * dt;
            leso.advance(y_prev, y, u);
            let z = leso.z();
            let u0 = b0 * (-4.0 * z[0] - 4.0 * z[1]);
            u = meaning.compensate(u0, z[2], b0);
            // After 0.4 s the identity holds to < 1 % (before, the observer
            // lag, about 3/ω0 times the rate of change of z3, dominates).
            if k > 400 {
                worst = worst.max((u / j + d - u0 / b0).abs());
            }
        }
        // |u0/b0| starts at 4 m/s²: the mismatch stays below 1 % of it.
        assert!(worst < 0.025, "ÿ − u0/b0 up to {worst}");
        assert!(y.abs() < 1e-3 && v.abs() < 1e-3, "y = {y}, v = {v}");
    }

    #[test]
    fn printed_gains_are_literal() {
        assert_eq!(LesoGains::printed().betas(10.0), [30.0, 30.0, 10.0]);
        assert_eq!(LesoGains::Bandwidth.betas(10.0), [30.0, 300.0, 1000.0]);
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(Leso::new(0.0, 1.0, LesoGains::Bandwidth, 1e-3).is_err());
        assert!(Leso::new(f64::INFINITY, 1.0, LesoGains::Bandwidth, 1e-3).is_err());
        assert!(Leso::new(10.0, 0.0, LesoGains::Bandwidth, 1e-3).is_err());
        assert!(Leso::new(10.0, 1.0, LesoGains::Bandwidth, -1e-3).is_err());
        assert!(
            Leso::new(
                10.0,
                1.0,
                LesoGains::Printed {
                    c: [1.0, f64::NAN, 1.0]
                },
                1e-3
            )
            .is_err()
        );
    }

    #[test]
    fn options_parse_from_toml() {
        #[derive(Deserialize)]
        struct W {
            g: LesoGains,
            m: B0Meaning,
        }
        let w: W = toml::from_str("g = \"bandwidth\"\nm = \"input_gain\"").unwrap();
        assert_eq!((w.g, w.m), (LesoGains::Bandwidth, B0Meaning::InputGain));
        let w: W = toml::from_str("g = { printed = {} }\nm = \"inertia\"").unwrap();
        assert_eq!((w.g, w.m), (LesoGains::printed(), B0Meaning::Inertia));
        let w: W =
            toml::from_str("g = { printed = { c = [1.0, 2.0, 3.0] } }\nm = \"inertia\"").unwrap();
        assert_eq!(w.g, LesoGains::Printed { c: [1.0, 2.0, 3.0] });
        assert!(toml::from_str::<W>("g = { printed = { k = 1 } }\nm = \"inertia\"").is_err());
    }
}
