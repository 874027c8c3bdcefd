//! Numerical integrators for one agent over one control period with the
//! input held: fixed-step classic RK4 (default) and adaptive Dormand–Prince
//! 5(4) with error control (a reference for accuracy checks).
//!
//! Both work on fixed-size arrays and allocate nothing.
//!
//! ## References
//! * J. R. Dormand, P. J. Prince, "A family of embedded Runge–Kutta formulae",
//!   J. Comp. Appl. Math. 6 (1980) 19–26.
//! * E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential
//!   Equations I*, §II.4 (step-size control) and §II.5 (DOPRI5 tableau).

use serde::{Deserialize, Serialize};

/// Which integrator steps the plant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Classic fixed-step fourth-order Runge–Kutta, one step per `dt`.
    #[default]
    Rk4,
    /// Adaptive Dormand–Prince 5(4) inside each `dt`, tolerances `rtol`/`atol`.
    Dopri5,
}

#[inline]
fn axpy<const N: usize>(y: &[f64; N], h: f64, k: &[f64; N]) -> [f64; N] {
    let mut out = *y;
    for i in 0..N {
        out[i] += h * k[i];
    }
    out
}

/// One classic RK4 step of size `h` from `(t, y)` for `ẏ = f(t, y)`.
#[inline]
pub fn rk4_step<const N: usize>(
    f: &mut impl FnMut(f64, &[f64; N]) -> [f64; N],
    t: f64,
    y: &[f64; N],
    h: f64,
) -> [f64; N] {
    let k1 = f(t, y);
    rk4_step_from_k1(f, t, y, h, &k1)
}

/// [`rk4_step`] with its first stage `k1 = f(t, y)` already evaluated by the
/// caller (e.g. with trigonometry shared with other work at the same state);
/// bit-identical to `rk4_step` when `k1` is exactly `f(t, y)`.
// (Always inlined: the stepping loop's sequential and parallel paths both
// call it, and as a call of its own it costs the 1- and 3-agent loops 2 %.)
#[inline(always)]
pub fn rk4_step_from_k1<const N: usize>(
    f: &mut impl FnMut(f64, &[f64; N]) -> [f64; N],
    t: f64,
    y: &[f64; N],
    h: f64,
    k1: &[f64; N],
) -> [f64; N] {
    let k1 = *k1;
    let k2 = f(t + 0.5 * h, &axpy(y, 0.5 * h, &k1));
    let k3 = f(t + 0.5 * h, &axpy(y, 0.5 * h, &k2));
    let k4 = f(t + h, &axpy(y, h, &k3));
    let mut out = *y;
    let h6 = h / 6.0;
    for i in 0..N {
        out[i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    }
    out
}

/// Settings of the adaptive Dormand–Prince integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dopri5Settings {
    /// Relative tolerance per component.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: f64,
    /// Most sub-steps allowed inside one call before giving up.
    pub max_steps: usize,
}

impl Default for Dopri5Settings {
    fn default() -> Self {
        Dopri5Settings {
            rtol: 1e-8,
            atol: 1e-10,
            max_steps: 100_000,
        }
    }
}

/// The adaptive integrator failed to reach the end of the interval.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("adaptive step size collapsed to {h:e} s at t = {t} s")]
pub struct StepSizeError {
    /// Time reached.
    pub t: f64,
    /// Last step size tried.
    pub h: f64,
}

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error coefficients: b (5th order) − b̂ (4th order).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Integrates `ẏ = f(t, y)` from `t0` to `t1` with adaptive Dormand–Prince
/// 5(4) steps. `h` carries the step-size guess between calls (pass the
/// interval length the first time); it is updated in place.
pub fn dopri5_integrate<const N: usize>(
    f: &mut impl FnMut(f64, &[f64; N]) -> [f64; N],
    t0: f64,
    t1: f64,
    y0: &[f64; N],
    h: &mut f64,
    s: &Dopri5Settings,
) -> Result<[f64; N], StepSizeError> {
    let mut t = t0;
    let mut y = *y0;
    let span = t1 - t0;
    if span <= 0.0 {
        return Ok(y);
    }
    let mut hh = h.abs().min(span).max(span * 1e-12);
    let mut k1 = f(t, &y);
    for _ in 0..s.max_steps {
        let last = t + hh >= t1 - 1e-14 * span.max(1.0);
        if last {
            hh = t1 - t;
        }
        let mut tmp = [0.0; N];
        for i in 0..N {
            tmp[i] = y[i] + hh * A21 * k1[i];
        }
        let k2 = f(t + C2 * hh, &tmp);
        for i in 0..N {
            tmp[i] = y[i] + hh * (A31 * k1[i] + A32 * k2[i]);
        }
        let k3 = f(t + C3 * hh, &tmp);
        for i in 0..N {
            tmp[i] = y[i] + hh * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        let k4 = f(t + C4 * hh, &tmp);
        for i in 0..N {
            tmp[i] = y[i] + hh * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        let k5 = f(t + C5 * hh, &tmp);
        for i in 0..N {
            tmp[i] =
                y[i] + hh * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        let k6 = f(t + hh, &tmp);
        let mut ynew = [0.0; N];
        for i in 0..N {
            ynew[i] = y[i] + hh * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
        }
        let k7 = f(t + hh, &ynew);
        let mut err = 0.0_f64;
        for i in 0..N {
            let e =
                hh * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = s.atol + s.rtol * y[i].abs().max(ynew[i].abs());
            let r = (e / sc).abs();
            // NaN compares false with max: count it as a failed step.
            err = if r.is_nan() || !ynew[i].is_finite() {
                f64::INFINITY
            } else {
                err.max(r)
            };
        }
        if !err.is_finite() {
            err = 1e10;
        }
        if err <= 1.0 {
            t += hh;
            y = ynew;
            k1 = k7; // FSAL
            let fac = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            if last {
                *h = hh * fac;
                return Ok(y);
            }
            hh *= fac;
        } else {
            hh *= (0.9 * err.powf(-0.2)).clamp(0.1, 1.0);
            if hh < 1e-14 * span.max(1e-300) {
                return Err(StepSizeError { t, h: hh });
            }
        }
    }
    Err(StepSizeError { t, h: hh })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn oscillator(_t: f64, y: &[f64; 2]) -> [f64; 2] {
        [y[1], -y[0]]
    }

    #[test]
    fn rk4_is_fourth_order_on_an_oscillator() {
        let err = |n: usize| {
            let h = 1.0 / n as f64;
            let mut y = [1.0, 0.0];
            let mut f = oscillator;
            for k in 0..n {
                y = rk4_step(&mut f, k as f64 * h, &y, h);
            }
            (y[0] - 1f64.cos()).abs()
        };
        let order = (err(20) / err(40)).log2();
        assert!((order - 4.0).abs() < 0.15, "order {order}");
    }

    #[test]
    fn dopri5_meets_tolerance() {
        let mut f = oscillator;
        let mut h = 1.0;
        let s = Dopri5Settings {
            rtol: 1e-11,
            atol: 1e-12,
            max_steps: 100_000,
        };
        let y = dopri5_integrate(&mut f, 0.0, 10.0, &[1.0, 0.0], &mut h, &s).unwrap();
        assert!((y[0] - 10f64.cos()).abs() < 1e-9);
        assert!((y[1] + 10f64.sin()).abs() < 1e-9);
    }

    #[test]
    fn dopri5_reports_collapse() {
        // ẏ = y² from y = 1 blows up at t = 1.
        let mut f = |_t: f64, y: &[f64; 1]| [y[0] * y[0]];
        let mut h = 0.1;
        let r = dopri5_integrate(&mut f, 0.0, 2.0, &[1.0], &mut h, &Dopri5Settings::default());
        assert!(r.is_err());
    }
}
