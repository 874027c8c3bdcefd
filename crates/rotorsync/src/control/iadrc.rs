//! Improved active disturbance rejection control (IADRC), Section 3.2 and the
//! inner loop of Figure 4: ITD (Eq. 20) → NLPD (Eq. 22) → disturbance
//! compensation (Eq. 19), with the LESO (Eq. 18) estimating the channel's
//! state and lumped disturbance.
//!
//! Sampled: [`Iadrc::update`] runs once per control period at each new sample
//! and returns the input to hold until the next one.

use serde::{Deserialize, Serialize};

use super::gain::NonlinearGain;
use super::itd::{Itd, ItdParams};
use super::leso::{B0Meaning, Leso, LesoGains};
use super::nlpid::NlpdParams;
use crate::paper::{self, LesoColumn};

/// Invalid parameters of a control block (returned by the constructors and
/// `validate` methods; the per-step functions never fail).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A parameter is out of its admissible range.
    #[error("invalid control parameter {name} = {value}: must be {requirement}")]
    InvalidParameter {
        /// Dotted name of the parameter, e.g. `nlpd.e1.alpha`.
        name: String,
        /// The value given.
        value: f64,
        /// What the value must satisfy, e.g. `positive and finite`.
        requirement: &'static str,
    },
    /// Reference formulas that cannot be used (e.g. both `z` and `altitude`).
    #[error("{reason}")]
    References {
        /// Why.
        reason: String,
    },
    /// The exact discretisation of a linear block produced non-finite numbers.
    #[error("LESO discretisation is not finite for omega0 = {omega0} rad/s, dt = {dt} s")]
    Discretisation {
        /// Observer bandwidth ω0 in rad/s.
        omega0: f64,
        /// Control period in s.
        dt: f64,
    },
}

impl ControlError {
    /// Shorthand for [`ControlError::InvalidParameter`].
    pub(super) fn invalid(name: impl Into<String>, value: f64, requirement: &'static str) -> Self {
        Self::InvalidParameter {
            name: name.into(),
            value,
            requirement,
        }
    }
}

/// `Ok(())` if `value` is finite and strictly positive.
pub(super) fn check_positive(name: &str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ControlError::invalid(name, value, "positive and finite"))
    }
}

/// `Ok(())` if `value` is finite and not negative.
pub(super) fn check_non_negative(name: &str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ControlError::invalid(
            name,
            value,
            "non-negative and finite",
        ))
    }
}

/// `Ok(())` if `value` is finite.
pub(super) fn check_finite(name: &str, value: f64) -> Result<(), ControlError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ControlError::invalid(name, value, "finite"))
    }
}

/// Parameters of one IADRC channel (altitude, φ, θ or ψ), Tables 3–5.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IadrcParams {
    /// Observer bandwidth ω0 (rad/s, > 0), Table 3.
    pub omega0: f64,
    /// The tabulated `b0` (> 0), Table 3; its meaning is set by `b0_meaning`.
    pub b0: f64,
    /// Observer gain parameterisation (default `bandwidth`).
    #[serde(default)]
    pub leso_gains: LesoGains,
    /// Reading of `b0` (default `inertia`: `b̂ = 1/b0`, `U = u0 − b0·z3`).
    #[serde(default)]
    pub b0_meaning: B0Meaning,
    /// Tracking differentiator (default Table 4, unit-gain form).
    #[serde(default)]
    pub itd: ItdParams,
    /// Nonlinear PD state-error feedback, Table 5.
    pub nlpd: NlpdParams,
}

impl IadrcParams {
    /// A channel from its column of Table 3 (`(ω0, b0)`) and of Table 5
    /// (`(k11, k12, k21, k22, μ1, μ2, α1, α2)`), with the default options.
    const fn from_tables(leso: LesoColumn, nlpd: [f64; 8]) -> Self {
        let [k11, k12, k21, k22, mu1, mu2, a1, a2] = nlpd;
        Self {
            omega0: leso.omega0,
            b0: leso.b0,
            leso_gains: LesoGains::Bandwidth,
            b0_meaning: B0Meaning::Inertia,
            itd: ItdParams::paper(),
            nlpd: NlpdParams {
                e1: NonlinearGain::new(k11, k12, mu1, a1),
                e2: NonlinearGain::new(k21, k22, mu2, a2),
            },
        }
    }

    /// Leader altitude channel (`h = −z`, input thrust `f_t`), Tables 3–5
    /// ([`crate::paper::LESO`], [`crate::paper::NLPD`]).
    pub const fn paper_altitude() -> Self {
        Self::from_tables(paper::LESO.altitude, paper::NLPD.altitude)
    }

    /// Leader roll channel φ (input τx), Tables 3–5.
    pub const fn paper_roll() -> Self {
        Self::from_tables(paper::LESO.roll, paper::NLPD.roll)
    }

    /// Leader pitch channel θ (input τy), Tables 3–5.
    pub const fn paper_pitch() -> Self {
        Self::from_tables(paper::LESO.pitch, paper::NLPD.pitch)
    }

    /// Leader yaw channel ψ (input τz), Tables 3–5.
    pub const fn paper_yaw() -> Self {
        Self::from_tables(paper::LESO.yaw, paper::NLPD.yaw)
    }

    /// Checks every parameter (the constructors of the blocks check the rest).
    pub fn validate(&self) -> Result<(), ControlError> {
        check_positive("iadrc.omega0", self.omega0)?;
        check_positive("iadrc.b0", self.b0)?;
        self.itd.validate("iadrc.itd")?;
        self.nlpd.validate("iadrc.nlpd")
    }
}

/// One IADRC channel: ITD + LESO + NLPD with disturbance compensation
/// (Figure 4's inner loop, Eqs. 18–22).
///
/// Per period, at the new sample `k`:
/// 1. the ITD advances with the reference going from `r_{k−1}` to `r_k`;
/// 2. the LESO advances with the measurement going from `y_{k−1}` to `y_k`
///    and the input `U_{k−1}` that was applied (see [`Iadrc::set_applied`]);
/// 3. `u0 = f1(r1 − z1) + f2(r2 − z2)` (Eq. 22) and
///    `U = u0 − b0·z3` ([`B0Meaning::Inertia`]) or `U = u0 − z3/b0`
///    ([`B0Meaning::InputGain`], Eq. 19 as printed).
///
/// With the inertia reading and a converged observer the channel behaves as
/// `ÿ = u0/b0` (see [`B0Meaning`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Iadrc {
    params: IadrcParams,
    leso: Leso,
    itd: Itd,
    r_prev: f64,
    y_prev: f64,
    u_applied: f64,
    /// Set by `reset`: the next `update` is the first sample and advances nothing.
    fresh: bool,
}

impl Iadrc {
    /// A channel for control period `dt` (s, > 0), started at rest at zero
    /// (as after `reset(0, 0, 0)`).
    pub fn new(params: &IadrcParams, dt: f64) -> Result<Self, ControlError> {
        params.validate()?;
        let b_hat = params.b0_meaning.observer_gain(params.b0);
        let leso = Leso::new(params.omega0, b_hat, params.leso_gains, dt)?;
        let itd = Itd::new(params.itd, dt)?;
        Ok(Self {
            params: *params,
            leso,
            itd,
            r_prev: 0.0,
            y_prev: 0.0,
            u_applied: 0.0,
            fresh: true,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &IadrcParams {
        &self.params
    }

    /// Restarts the channel at a sample with output `y0`, output rate `ydot0`
    /// and reference `r0`.
    ///
    /// The LESO starts at `(y0, ydot0, 0)` and the ITD at `(r1 = y0, r2 = 0)`:
    /// a bumpless start, the tracked reference leaves from where the output
    /// is and moves smoothly towards `r`, so the first error `r1 − z1` is zero.
    /// `y0` and `r0` are remembered as the previous samples for the next
    /// [`Iadrc::update`]; the input held over the first period is taken to be
    /// 0 unless [`Iadrc::control`] or [`Iadrc::set_applied`] says otherwise.
    pub fn reset(&mut self, y0: f64, ydot0: f64, r0: f64) {
        self.leso.reset([y0, ydot0, 0.0]);
        self.itd.reset(y0, 0.0);
        self.r_prev = r0;
        self.y_prev = y0;
        self.u_applied = 0.0;
        self.fresh = true;
    }

    /// One control period at the new sample (hot path): advances the ITD and
    /// the LESO over the elapsed period, then returns [`Iadrc::control`].
    /// `r_now` is the reference and `y_now` the measured output at this sample.
    #[inline]
    pub fn update(&mut self, r_now: f64, y_now: f64) -> f64 {
        if self.fresh {
            // First sample after `reset`: no period has elapsed yet.
            self.fresh = false;
        } else {
            self.itd.advance(self.r_prev, r_now);
            self.leso.advance(self.y_prev, y_now, self.u_applied);
        }
        self.r_prev = r_now;
        self.y_prev = y_now;
        self.control()
    }

    /// [`Iadrc::update`] of several independent channels, bit-identical to
    /// updating each in turn; the differentiators advance together (see
    /// `Itd::advance_all`), which shortens the critical path of a cascade.
    #[inline]
    pub(crate) fn update_all<const N: usize>(
        chs: [&mut Iadrc; N],
        r_now: [f64; N],
        y_now: [f64; N],
    ) -> [f64; N] {
        let mut out = [0.0; N];
        if chs.iter().any(|c| c.fresh) {
            for (k, c) in chs.into_iter().enumerate() {
                out[k] = c.update(r_now[k], y_now[k]);
            }
            return out;
        }
        let mut chs = chs;
        let r_prev = chs.each_ref().map(|c| c.r_prev);
        let mut itds = chs.each_mut().map(|c| &mut c.itd);
        Itd::advance_all(&mut itds, r_prev, r_now);
        for (k, c) in chs.into_iter().enumerate() {
            c.leso.advance(c.y_prev, y_now[k], c.u_applied);
            c.r_prev = r_now[k];
            c.y_prev = y_now[k];
            out[k] = c.control();
        }
        out
    }

    /// The control `U` from the current tracker and observer states, without
    /// advancing them; stored as the presumptive applied input. Call it right
    /// after [`Iadrc::reset`] to get the input for the first period.
    #[inline]
    pub fn control(&mut self) -> f64 {
        let z = self.leso.z();
        let u0 = self
            .params
            .nlpd
            .eval(self.itd.r1() - z[0], self.itd.r2() - z[1]);
        let u = self.params.b0_meaning.compensate(u0, z[2], self.params.b0);
        self.u_applied = u;
        u
    }

    /// Declares the input actually applied over the current period (e.g.
    /// after saturation), so that the observer sees what the plant got.
    pub fn set_applied(&mut self, u_applied: f64) {
        self.u_applied = u_applied;
    }

    /// The LESO estimates `[z1, z2, z3]`.
    pub fn observer(&self) -> [f64; 3] {
        self.leso.z()
    }

    /// The ITD outputs `[r1, r2]`.
    pub fn tracker(&self) -> [f64; 2] {
        [self.itd.r1(), self.itd.r2()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;
    const MASS: f64 = 0.964;
    const G: f64 = 9.81;
    const IXX: f64 = 8.5532e-3;
    const IZZ: f64 = 1.476e-2;

    /// Closes the loop on `ÿ = U/inertia + accel` (U held over each period,
    /// integrated exactly) from rest at 0 with a reference step to `step`.
    /// `clamp` limits the applied input. Returns the output trajectory.
    fn closed_loop(
        params: &IadrcParams,
        inertia: f64,
        accel: f64,
        step: f64,
        t_end: f64,
        clamp: Option<(f64, f64)>,
    ) -> Vec<f64> {
        let mut ctl = Iadrc::new(params, DT).unwrap();
        let (mut y, mut v) = (0.0, 0.0);
        ctl.reset(y, v, 0.0);
        let mut u = ctl.control();
        let n = (t_end / DT).round() as usize;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            if let Some((lo, hi)) = clamp {
                u = u.clamp(lo, hi);
                ctl.set_applied(u);
            }
            let a = u / inertia + accel;
            y += v * DT + 0.5 * a * DT * DT;
            v += a * DT;
            out.push(y);
            if !y.is_finite() || y.abs() > 1e6 {
                break;
            }
            u = ctl.update(step, y);
        }
        out
    }

    fn assert_settles(traj: &[f64], target: f64, tol: f64) {
        let tail = &traj[traj.len() - 2000..];
        let worst = tail.iter().map(|y| (y - target).abs()).fold(0.0, f64::max);
        assert!(worst < tol, "last 2 s off the target by up to {worst}");
    }

    #[test]
    fn altitude_follows_a_step_without_steady_state_error() {
        let traj = closed_loop(&IadrcParams::paper_altitude(), MASS, -G, 1.0, 10.0, None);
        assert_eq!(traj.len(), 10_000);
        assert_settles(&traj, 1.0, 1e-4);
        // Gravity is absorbed by z3: no feed-forward, yet no offset.
        let max = traj.iter().copied().fold(f64::MIN, f64::max);
        assert!(max < 1.1, "overshoot to {max}");
    }

    #[test]
    fn altitude_with_saturated_thrust_still_settles() {
        let clamp = Some((0.0, 2.0 * MASS * G));
        let traj = closed_loop(&IadrcParams::paper_altitude(), MASS, -G, 1.0, 10.0, clamp);
        assert_settles(&traj, 1.0, 1e-4);
    }

    #[test]
    fn every_paper_channel_is_stable_with_the_inertia_reading() {
        let cases = [
            (IadrcParams::paper_roll(), IXX, 0.1),
            (IadrcParams::paper_pitch(), IXX, 0.1),
            (IadrcParams::paper_yaw(), IZZ, 0.5),
        ];
        for (p, j, step) in cases {
            let traj = closed_loop(&p, j, 0.0, step, 15.0, None);
            assert_eq!(traj.len(), 15_000, "{p:?} diverged");
            assert_settles(&traj, step, 1e-3 * step);
        }
    }

    #[test]
    fn printed_b0_meaning_diverges_on_the_roll_channel() {
        let p = IadrcParams {
            b0_meaning: B0Meaning::InputGain,
            ..IadrcParams::paper_roll()
        };
        let traj = closed_loop(&p, IXX, 0.0, 0.1, 0.1, None);
        let last = *traj.last().unwrap();
        assert!(
            !last.is_finite() || last.abs() > 1e6,
            "still bounded: φ = {last}"
        );
    }

    #[test]
    fn bumpless_reset_and_accessors() {
        let mut c = Iadrc::new(&IadrcParams::paper_altitude(), DT).unwrap();
        c.reset(2.0, 0.5, 3.0);
        assert_eq!(c.observer(), [2.0, 0.5, 0.0]);
        assert_eq!(c.tracker(), [2.0, 0.0]);
        // u0 = f2(0 − 0.5) only, z3 = 0.
        let expected = c.params().nlpd.e2.eval(-0.5);
        assert_eq!(c.control(), expected);
    }

    #[test]
    fn update_all_is_bit_identical_to_update() {
        let params = [
            IadrcParams::paper_altitude(),
            IadrcParams::paper_roll(),
            IadrcParams::paper_pitch(),
            IadrcParams::paper_yaw(),
        ];
        let mut one = params.map(|p| Iadrc::new(&p, DT).unwrap());
        for (k, c) in one.iter_mut().enumerate() {
            c.reset(0.1 * k as f64, 0.0, 0.0);
        }
        let mut all = one.clone();
        for n in 0..2000 {
            let t = n as f64 * DT;
            let r: [f64; 4] = std::array::from_fn(|k| (t * (k + 1) as f64).cos());
            let y: [f64; 4] = std::array::from_fn(|k| 0.3 * (2.0 * t + k as f64).sin());
            if n == 700 {
                // A reset on one channel: the next update is a first sample
                // there only (the mixed case).
                one[2].reset(y[2], 0.5, r[2]);
                all[2].reset(y[2], 0.5, r[2]);
            }
            let u_one: [f64; 4] = std::array::from_fn(|k| one[k].update(r[k], y[k]));
            let u_all = Iadrc::update_all(all.each_mut(), r, y);
            for k in 0..4 {
                assert_eq!(u_one[k].to_bits(), u_all[k].to_bits(), "n {n} k {k}");
                assert_eq!(one[k], all[k], "n {n} k {k}");
                // Saturation fed back on some channels.
                let applied = u_one[k].clamp(-0.05, 50.0);
                one[k].set_applied(applied);
                all[k].set_applied(applied);
            }
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        let p = IadrcParams::paper_roll();
        assert!(Iadrc::new(&IadrcParams { b0: 0.0, ..p }, DT).is_err());
        assert!(Iadrc::new(&IadrcParams { omega0: -1.0, ..p }, DT).is_err());
        assert!(Iadrc::new(&p, f64::NAN).is_err());
        let mut bad = p;
        bad.nlpd.e2.alpha = -0.5;
        let err = Iadrc::new(&bad, DT).unwrap_err();
        assert!(err.to_string().contains("iadrc.nlpd.e2.alpha"), "{err}");
    }

    #[test]
    fn params_round_trip_and_override_through_toml() {
        let p = IadrcParams::paper_pitch();
        let text = toml::to_string(&p).unwrap();
        let back: IadrcParams = toml::from_str(&text).unwrap();
        assert_eq!(back, p);
        let minimal = "omega0 = 100.0\nb0 = 0.01\n[nlpd.e1]\nk1 = 1.0\nk2 = 0.0\nmu = 0.0\nalpha = 1.0\n\
                       [nlpd.e2]\nk1 = 2.0\nk2 = 0.0\nmu = 0.0\nalpha = 1.0\n";
        let q: IadrcParams = toml::from_str(minimal).unwrap();
        assert_eq!(q.leso_gains, LesoGains::Bandwidth);
        assert_eq!(q.b0_meaning, B0Meaning::Inertia);
        assert_eq!(q.itd, ItdParams::paper());
        assert!(toml::from_str::<IadrcParams>(&format!("{minimal}\n[extra]\nx = 1")).is_err());
    }
}
