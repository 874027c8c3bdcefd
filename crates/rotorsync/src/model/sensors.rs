//! Sensors: what an agent's own controller sees of itself, and what it
//! broadcasts to the team (the same measurement).
//!
//! Four quantities, three axes each: position `[x y z]` [m] and velocity
//! `[ẋ ẏ ż]` [m/s] in the inertial frame (z down), attitude `[φ θ ψ]`
//! [rad] and body rates `[p q r]` [rad/s]. A measured quantity is sampled
//! every `period` (a whole number of steps, from t = 0) and held between
//! samples; a sample of the true value x at t_k is
//!
//! ```text
//! y_k = x(t_k) + b_k + σ·n_k          b_{k+1} = b_k + σ_b·√P·m_k,  b_0 = 0
//! ```
//!
//! with n, m unit normal deviates, σ the white-noise standard deviation,
//! σ_b the bias random walk [unit/√s] and P the period [s]: the bias after
//! t seconds has variance σ_b²·t. A quantity without a sensor is read
//! exactly, at every step.
//!
//! What the controller gets: the team snapshot's own channels (x, y,
//! altitude = −z, ψ and ẋ, ẏ, ḣ = −ż, r) and [`crate::control::OwnView`]'s
//! attitude, its (sin ψ, cos ψ), and a measured state whose positions,
//! angles and rates are the measurements, whose body velocities are the
//! measured inertial velocity turned into the measured body frame (the
//! true ones without a velocity sensor), and whose rotor speeds are the
//! true ones.
//!
//! Randomness: each quantity of each agent has its own stream
//! ([`crate::rng::Stream::keyed`]`(seed, "sensor.position", id)`, …), and
//! each sample draws three normals for the noise (when σ ≠ 0) then three
//! for the walk (when σ_b ≠ 0): samples do not depend on the thread count,
//! on the other quantities or on the other agents.

use super::{AgentState, EulerTrig, inertial_velocity_trig};
use crate::rng::{Normals, Stream};
use serde::{Deserialize, Serialize};

/// A measured quantity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// Inertial position `[x y z]` [m].
    Position,
    /// Inertial velocity `[ẋ ẏ ż]` [m/s].
    Velocity,
    /// Euler angles `[φ θ ψ]` [rad].
    Attitude,
    /// Body rates `[p q r]` [rad/s].
    Rates,
}

impl Quantity {
    /// The four, in the order of [`SensorsSpec::quantities`].
    pub const ALL: [Quantity; 4] = [
        Quantity::Position,
        Quantity::Velocity,
        Quantity::Attitude,
        Quantity::Rates,
    ];

    /// The key in a scenario file.
    pub fn key(self) -> &'static str {
        match self {
            Quantity::Position => "position",
            Quantity::Velocity => "velocity",
            Quantity::Attitude => "attitude",
            Quantity::Rates => "rates",
        }
    }

    /// The purpose of its random stream.
    pub fn stream_purpose(self) -> &'static str {
        match self {
            Quantity::Position => "sensor.position",
            Quantity::Velocity => "sensor.velocity",
            Quantity::Attitude => "sensor.attitude",
            Quantity::Rates => "sensor.rates",
        }
    }
}

/// A sensor's parameters in physical units, before the period is turned
/// into steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorParams {
    /// White-noise standard deviation σ per axis.
    pub sigma: [f64; 3],
    /// Bias random walk σ_b per axis [unit/√s].
    pub bias_walk: [f64; 3],
    /// Sample period [s]; `None`: every step.
    pub period: Option<f64>,
}

impl SensorParams {
    /// No noise, no bias, every step: the true value.
    pub const EXACT: SensorParams = SensorParams {
        sigma: [0.0; 3],
        bias_walk: [0.0; 3],
        period: None,
    };
}

/// Named sensor parameters (`preset = "gps"` …).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// A GNSS receiver: position and velocity at 10 Hz.
    Gps,
    /// An IMU with attitude estimation: attitude and rates at 200 Hz.
    Imu,
    /// The true value at every step (no sensor).
    Exact,
}

impl Preset {
    /// 0.5° [rad].
    const HALF_DEGREE: f64 = 0.5 * std::f64::consts::PI / 180.0;

    /// The preset's parameters for `q`, or why it has none.
    ///
    /// | preset | quantity | σ | σ_b [/√s] | period |
    /// |---|---|---|---|---|
    /// | `gps` | position | 1.5, 1.5, 3.0 m | 0.05 m | 0.1 s |
    /// | `gps` | velocity | 0.1, 0.1, 0.2 m/s | 0 | 0.1 s |
    /// | `imu` | attitude | 0.5° each | 0.0005 rad | 0.005 s |
    /// | `imu` | rates | 0.01 rad/s each | 0.0001 rad/s | 0.005 s |
    pub fn params(self, q: Quantity) -> Result<SensorParams, &'static str> {
        use Quantity::*;
        Ok(match (self, q) {
            (Preset::Exact, _) => SensorParams::EXACT,
            (Preset::Gps, Position) => SensorParams {
                sigma: [1.5, 1.5, 3.0],
                bias_walk: [0.05; 3],
                period: Some(0.1),
            },
            (Preset::Gps, Velocity) => SensorParams {
                sigma: [0.1, 0.1, 0.2],
                bias_walk: [0.0; 3],
                period: Some(0.1),
            },
            (Preset::Imu, Attitude) => SensorParams {
                sigma: [Self::HALF_DEGREE; 3],
                bias_walk: [0.0005; 3],
                period: Some(0.005),
            },
            (Preset::Imu, Rates) => SensorParams {
                sigma: [0.01; 3],
                bias_walk: [0.0001; 3],
                period: Some(0.005),
            },
            (Preset::Gps, _) => return Err("the gps preset measures position and velocity"),
            (Preset::Imu, _) => return Err("the imu preset measures attitude and rates"),
        })
    }
}

/// One validated sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorSpec {
    /// White-noise standard deviation σ per axis (≥ 0).
    pub sigma: [f64; 3],
    /// Bias random walk σ_b per axis [unit/√s] (≥ 0).
    pub bias_walk: [f64; 3],
    /// Sample period in steps (≥ 1).
    pub period: usize,
}

impl SensorSpec {
    /// Whether it reads the true value at every step (no noise, no bias,
    /// period one step).
    pub fn is_exact(&self) -> bool {
        self.period == 1 && self.sigma == [0.0; 3] && self.bias_walk == [0.0; 3]
    }
}

/// The validated sensors of one agent, by quantity (`None`: read exactly).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorsSpec {
    /// Position, velocity, attitude, rates ([`Quantity::ALL`]'s order).
    pub quantities: [Option<SensorSpec>; 4],
}

impl SensorsSpec {
    /// Whether no quantity has a sensor.
    pub fn is_exact(&self) -> bool {
        self.quantities.iter().all(Option::is_none)
    }
}

/// The run-time state of one sensor.
struct Channel {
    sigma: [f64; 3],
    /// σ_b·√P per axis: the walk's step per sample.
    walk: [f64; 3],
    noisy: bool,
    walks: bool,
    period: usize,
    /// Steps until the next sample.
    left: usize,
    bias: [f64; 3],
    held: [f64; 3],
    normals: Normals,
}

impl Channel {
    fn new(spec: &SensorSpec, dt: f64, stream: Stream) -> Self {
        let step = (spec.period as f64 * dt).sqrt();
        Channel {
            sigma: spec.sigma,
            walk: spec.bias_walk.map(|b| b * step),
            noisy: spec.sigma != [0.0; 3],
            walks: spec.bias_walk != [0.0; 3],
            period: spec.period,
            left: spec.period,
            bias: [0.0; 3],
            held: [0.0; 3],
            normals: Normals::new(stream),
        }
    }

    /// A sample of the true value `x`: noise, then the walk of the bias.
    #[inline]
    fn measure(&mut self, x: [f64; 3]) {
        if self.noisy {
            for (k, h) in self.held.iter_mut().enumerate() {
                *h = x[k] + self.bias[k] + self.sigma[k] * self.normals.draw();
            }
        } else if self.walks {
            self.held = std::array::from_fn(|k| x[k] + self.bias[k]);
        } else {
            self.held = x;
        }
        if self.walks {
            for (b, w) in self.bias.iter_mut().zip(self.walk) {
                *b += w * self.normals.draw();
            }
        }
    }

    /// One step has passed: whether a sample is due now.
    #[inline]
    fn due(&mut self) -> bool {
        self.left -= 1;
        if self.left == 0 {
            self.left = self.period;
            true
        } else {
            false
        }
    }
}

/// The true value of `q` in state `s` (trigonometry `trig` for the velocity).
#[inline]
fn truth(q: Quantity, s: &AgentState, trig: &mut Option<EulerTrig>) -> [f64; 3] {
    match q {
        Quantity::Position => [s[0], s[1], s[2]],
        Quantity::Velocity => {
            let trig = trig.get_or_insert_with(|| EulerTrig::of(s));
            inertial_velocity_trig(s, trig)
        }
        Quantity::Attitude => [s[3], s[4], s[5]],
        Quantity::Rates => [s[9], s[10], s[11]],
    }
}

/// What an agent has measured of itself at a control instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measured {
    /// The measured state (module documentation).
    pub state: AgentState,
    /// Measured inertial velocity `[ẋ ẏ ż]` [m/s].
    pub velocity: [f64; 3],
    /// `(sin ψ, cos ψ)` of the measured ψ.
    pub psi_sin_cos: (f64, f64),
}

/// The sensors of one agent at run time.
pub struct Sensors {
    channels: [Option<Channel>; 4],
    /// The trigonometry of the held attitude sample (with an attitude
    /// sensor; computed once per sample).
    att_trig: EulerTrig,
    measured: Measured,
}

/// The trigonometry of the angles `a = [φ θ ψ]`.
fn trig_of(a: [f64; 3]) -> EulerTrig {
    EulerTrig::of(&[0.0, 0.0, 0.0, a[0], a[1], a[2]])
}

impl Sensors {
    /// The sensors of `spec` for steps of `dt`, their noise from
    /// `Stream::keyed(seed, "sensor.<quantity>", id)`, with their first
    /// samples (t = 0) taken of `state`.
    pub fn new(spec: &SensorsSpec, dt: f64, seed: u64, id: &str, state: &AgentState) -> Self {
        let mut channels: [Option<Channel>; 4] = Default::default();
        let mut trig = None;
        for (k, q) in Quantity::ALL.into_iter().enumerate() {
            if let Some(s) = &spec.quantities[k] {
                let mut c = Channel::new(s, dt, Stream::keyed(seed, q.stream_purpose(), id));
                c.measure(truth(q, state, &mut trig));
                channels[k] = Some(c);
            }
        }
        let att_trig = trig_of(channels[2].as_ref().map_or([0.0; 3], |c| c.held));
        Sensors {
            channels,
            att_trig,
            measured: Measured::default(),
        }
    }

    /// After a step, `state` the new state: the samples now due.
    /// `trig` is the trigonometry of `state` if known; a velocity sample
    /// computes it and leaves it there.
    #[inline]
    pub(crate) fn tick(&mut self, state: &AgentState, trig: &mut Option<EulerTrig>) {
        for (k, q) in Quantity::ALL.into_iter().enumerate() {
            if let Some(c) = &mut self.channels[k]
                && c.due()
            {
                c.measure(truth(q, state, trig));
                if q == Quantity::Attitude {
                    self.att_trig = trig_of(c.held);
                }
            }
        }
    }

    /// What the agent has measured of itself, the true state being
    /// `state` (trigonometry `trig`): the held samples, the true values
    /// of the quantities without a sensor.
    #[inline]
    pub(crate) fn read(&mut self, state: &AgentState, trig: &EulerTrig) -> &Measured {
        let held = |k: usize| self.channels[k].as_ref().map(|c| c.held);
        let s = state;
        let pos = held(0).unwrap_or([s[0], s[1], s[2]]);
        let vel = held(1);
        let att = held(2);
        let rates = held(3).unwrap_or([s[9], s[10], s[11]]);
        let att_trig = match att {
            Some(_) => self.att_trig,
            None => *trig,
        };
        let att = att.unwrap_or([s[3], s[4], s[5]]);
        let (velocity, body) = match vel {
            Some(v) => (v, att_trig.rotate_transpose(&v)),
            None => (inertial_velocity_trig(s, trig), [s[6], s[7], s[8]]),
        };
        let m = &mut self.measured;
        m.state[..3].copy_from_slice(&pos);
        m.state[3..6].copy_from_slice(&att);
        m.state[6..9].copy_from_slice(&body);
        m.state[9..12].copy_from_slice(&rates);
        m.state[12..16].copy_from_slice(&s[12..16]);
        m.velocity = velocity;
        m.psi_sin_cos = att_trig.psi_sin_cos();
        &self.measured
    }

    /// The last [`Sensors::read`].
    pub(crate) fn measured(&self) -> &Measured {
        &self.measured
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(sigma: f64, walk: f64, period: usize) -> SensorSpec {
        SensorSpec {
            sigma: [sigma, 2.0 * sigma, 0.0],
            bias_walk: [walk, 0.0, 2.0 * walk],
            period,
        }
    }

    /// The measurement errors of `n` samples of a channel on a state at rest.
    fn errors(s: SensorSpec, key: &str, n: usize) -> Vec<[f64; 3]> {
        let dt = 0.01;
        let mut c = Channel::new(&s, dt, Stream::keyed(9, "sensor.position", key));
        let x = [1.0, -2.0, 3.0];
        (0..n)
            .map(|_| {
                c.measure(x);
                [c.held[0] - x[0], c.held[1] - x[1], c.held[2] - x[2]]
            })
            .collect()
    }

    #[test]
    fn white_noise_has_the_configured_sigma() {
        let n = 200_000;
        let e = errors(spec(1.5, 0.0, 1), "A", n);
        for (k, want) in [(0, 1.5), (1, 3.0)] {
            let mean = e.iter().map(|v| v[k]).sum::<f64>() / n as f64;
            let var = e.iter().map(|v| (v[k] - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            // Standard errors: σ/√n for the mean, σ²√(2/n) for the variance.
            assert!(
                mean.abs() < 5.0 * want / (n as f64).sqrt(),
                "{k}: mean {mean}"
            );
            let se = want * want * (2.0 / n as f64).sqrt();
            assert!((var - want * want).abs() < 5.0 * se, "{k}: var {var}");
            // Independent from one sample to the next.
            let lag = e.windows(2).map(|w| w[0][k] * w[1][k]).sum::<f64>() / n as f64;
            assert!(
                lag.abs() < 5.0 * want * want / (n as f64).sqrt(),
                "{k}: lag {lag}"
            );
        }
        // σ = 0 on an axis: exact there.
        assert!(e.iter().all(|v| v[2] == 0.0));
    }

    #[test]
    fn the_bias_walk_variance_grows_linearly() {
        // 4000 agents (streams), σ = 0, σ_b = 0.2 /√s, period 5 steps of
        // 0.01 s: the bias at sample k has variance σ_b²·k·0.05.
        let (agents, samples) = (4000, 400);
        let (walk, p) = (0.2, 5);
        let mut sum_sq = vec![[0.0; 2]; samples];
        for a in 0..agents {
            let e = errors(spec(0.0, walk, p), &format!("F{a}"), samples);
            for (k, v) in e.iter().enumerate() {
                sum_sq[k][0] += v[0] * v[0];
                sum_sq[k][1] += v[2] * v[2];
            }
            assert!(e.iter().all(|v| v[1] == 0.0));
        }
        for k in [10, 100, 399] {
            let t = k as f64 * p as f64 * 0.01;
            for (axis, sb) in [(0, walk), (1, 2.0 * walk)] {
                let var = sum_sq[k][axis] / agents as f64;
                let want = sb * sb * t;
                // A variance of a Gaussian from 4000 draws: σ²√(2/4000).
                let se = want * (2.0 / agents as f64).sqrt();
                assert!(
                    (var - want).abs() < 5.0 * se,
                    "k {k} axis {axis}: {var} vs {want}"
                );
            }
        }
        // The first sample has no bias yet.
        let e = errors(spec(0.0, walk, p), "F0", 1);
        assert_eq!(e[0], [0.0; 3]);
    }

    #[test]
    fn samples_are_held_between_instants() {
        let s = SensorsSpec {
            quantities: [Some(spec(0.1, 0.0, 3)), None, None, None],
        };
        let mut state = [0.0; 16];
        let mut sensors = Sensors::new(&s, 0.01, 1, "L", &state);
        let trig = EulerTrig::of(&state);
        let first = sensors.read(&state, &trig).state[0];
        let mut seen = vec![first];
        for step in 1..=9 {
            state[0] = step as f64; // the true x moves every step
            state[3] = 0.01 * step as f64; // attitude: read exactly
            let mut t = None;
            sensors.tick(&state, &mut t);
            let trig = EulerTrig::of(&state);
            let m = sensors.read(&state, &trig);
            assert_eq!(m.state[3], state[3]);
            seen.push(m.state[0]);
        }
        // Samples at steps 0, 3, 6, 9, held in between.
        for k in 0..10 {
            assert_eq!(seen[k], seen[k - k % 3], "step {k}");
            assert!(
                (seen[k] - (k - k % 3) as f64).abs() < 1.0,
                "step {k}: {}",
                seen[k]
            );
        }
        assert_ne!(seen[0], seen[3]);
    }

    #[test]
    fn presets_cover_their_quantities_only() {
        assert!(Preset::Gps.params(Quantity::Position).is_ok());
        assert!(Preset::Gps.params(Quantity::Attitude).is_err());
        assert!(Preset::Imu.params(Quantity::Rates).is_ok());
        assert!(Preset::Imu.params(Quantity::Velocity).is_err());
        assert_eq!(
            Preset::Exact.params(Quantity::Rates),
            Ok(SensorParams::EXACT)
        );
    }
}
