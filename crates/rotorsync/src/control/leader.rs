//! The leader's cascade, Figure 4: outer NLPIDs on x and y (Eq. 17,
//! Table 6) produce virtual accelerations, turned into φ_d, θ_d by the
//! inverse of Eq. (2); inner IADRCs (Eqs. 18–22, Tables 3–5) fly altitude
//! h = −z (thrust), φ, θ (torques) and ψ (torque).

use super::controller::{BuildContext, Command, Controller, OwnView, TeamView};
use super::iadrc::ControlError;
use super::registry::{ControllerConfig, ParseContext, check_iadrc, check_limits, control_field};
use super::{CommandLimits, Iadrc, IadrcParams, Nlpid, NlpidParams};
use crate::model::Wrench;
use crate::scenario::{Role, ScenarioError, with_defaults};
use crate::signal::Formula;
use serde::{Deserialize, Serialize};

/// Reference signals of the leader, formulas of t. The vertical reference
/// is given either as `altitude` (h, up-positive, the paper's usage) or as
/// `z` (Eq. 1's down axis, z = −h); absent references are 0.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct References {
    /// x_ref(t) [m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x: Option<Formula>,
    /// y_ref(t) [m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<Formula>,
    /// ψ_ref(t) [rad].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi: Option<Formula>,
    /// z_ref(t) [m], down-positive.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z: Option<Formula>,
    /// h_ref(t) = −z_ref(t) [m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub altitude: Option<Formula>,
}

/// The reference formulas compiled for the loop: value and time derivative.
#[derive(Clone, Debug)]
pub struct ReferenceSet {
    /// x_ref, y_ref, h_ref, ψ_ref.
    pub value: [Formula; 4],
    /// Their symbolic time derivatives.
    pub rate: [Formula; 4],
}

/// Why [`ReferenceSet::new`] refuses a `references` table.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ReferenceError {
    /// Both vertical references given.
    #[error("give either `z` or `altitude`, not both")]
    BothVertical,
    /// A target index beyond `[x, y, h, ψ]`.
    #[error("no reference target {0} (0..4: x, y, altitude, psi)")]
    NoTarget(usize),
    /// `−z_ref` could not be compiled from the `z` formula.
    #[error(transparent)]
    Formula(#[from] crate::signal::FormulaError),
}

/// Lets constructors that still report a `String` use `?` on
/// [`ReferenceSet::new`].
impl From<ReferenceError> for String {
    fn from(e: ReferenceError) -> String {
        e.to_string()
    }
}

impl ReferenceSet {
    /// Compiles references; fails when both `z` and `altitude` are given.
    pub fn new(r: &References) -> Result<Self, ReferenceError> {
        let zero = || Formula::constant(0.0);
        let h = match (&r.z, &r.altitude) {
            (Some(_), Some(_)) => return Err(ReferenceError::BothVertical),
            (Some(z), None) => Formula::parse(&format!("-({})", z.source()))?,
            (None, Some(h)) => h.clone(),
            (None, None) => zero(),
        };
        let value = [
            r.x.clone().unwrap_or_else(zero),
            r.y.clone().unwrap_or_else(zero),
            h,
            r.psi.clone().unwrap_or_else(zero),
        ];
        let rate = [
            value[0].checked_derivative()?,
            value[1].checked_derivative()?,
            value[2].checked_derivative()?,
            value[3].checked_derivative()?,
        ];
        Ok(ReferenceSet { value, rate })
    }

    /// `[x, y, h, ψ]` references at time t.
    #[inline]
    pub fn at(&self, t: f64) -> [f64; 4] {
        [
            self.value[0].eval(t),
            self.value[1].eval(t),
            self.value[2].eval(t),
            self.value[3].eval(t),
        ]
    }
}

/// [`super::tilt_from_acceleration`] with `(sin ψ, cos ψ)` given instead of
/// ψ: the same arithmetic, bit for bit (a test compares the two), without the
/// `sin_cos` the simulation has already computed for the state.
#[inline]
pub(crate) fn tilt_from_acceleration_sc(
    ux: f64,
    uy: f64,
    (s, c): (f64, f64),
    g: f64,
    max_tilt: f64,
) -> (f64, f64) {
    let phi_d = ((uy * c - ux * s) / g)
        .clamp(-1.0, 1.0)
        .asin()
        .clamp(-max_tilt, max_tilt);
    let theta_d = (-(ux * c + uy * s) / (g * phi_d.cos()))
        .clamp(-1.0, 1.0)
        .asin()
        .clamp(-max_tilt, max_tilt);
    (phi_d, theta_d)
}

/// Configuration of the leader's controller (`kind = "leader"`), the paper's
/// tables as defaults; any single number can be overridden in the scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderConfig {
    /// Reference signals.
    #[serde(default)]
    pub references: References,
    /// Outer x loop, NLPID (Table 6).
    pub x: NlpidParams,
    /// Outer y loop, NLPID (Table 6).
    pub y: NlpidParams,
    /// Altitude IADRC (Tables 3–5, column z).
    pub altitude: IadrcParams,
    /// Roll IADRC (column φ).
    pub roll: IadrcParams,
    /// Pitch IADRC (column θ).
    pub pitch: IadrcParams,
    /// Yaw IADRC (column ψ).
    pub yaw: IadrcParams,
    /// Optional command limits.
    #[serde(default)]
    pub limits: CommandLimits,
}

impl Default for LeaderConfig {
    fn default() -> Self {
        LeaderConfig {
            references: References::default(),
            x: NlpidParams::paper_x(),
            y: NlpidParams::paper_y(),
            altitude: IadrcParams::paper_altitude(),
            roll: IadrcParams::paper_roll(),
            pitch: IadrcParams::paper_pitch(),
            yaw: IadrcParams::paper_yaw(),
            limits: CommandLimits::default(),
        }
    }
}

/// Runtime state of the leader's cascade.
#[derive(Clone, Debug)]
pub struct Leader {
    refs: ReferenceSet,
    x: Nlpid,
    y: Nlpid,
    altitude: Iadrc,
    roll: Iadrc,
    pitch: Iadrc,
    yaw: Iadrc,
    limits: CommandLimits,
    max_tilt: f64,
    g: f64,
    dt: f64,
    last_refs: [f64; 4],
}

impl Leader {
    /// Builds the cascade for control period `dt` and gravity `g`.
    pub fn new(cfg: &LeaderConfig, dt: f64, g: f64) -> Result<Self, ControlError> {
        Ok(Leader {
            refs: ReferenceSet::new(&cfg.references).map_err(|e| ControlError::References {
                reason: e.to_string(),
            })?,
            x: Nlpid::new(cfg.x),
            y: Nlpid::new(cfg.y),
            altitude: Iadrc::new(&cfg.altitude, dt)?,
            roll: Iadrc::new(&cfg.roll, dt)?,
            pitch: Iadrc::new(&cfg.pitch, dt)?,
            yaw: Iadrc::new(&cfg.yaw, dt)?,
            limits: cfg.limits.clone(),
            max_tilt: cfg
                .limits
                .max_tilt_deg
                .map_or(f64::INFINITY, f64::to_radians),
            g,
            dt,
            last_refs: [0.0; 4],
        })
    }

    /// Resets all loop states to the agent's initial state (bumpless start).
    pub fn reset(
        &mut self,
        t0: f64,
        ch: &super::ChannelSample,
        att: [f64; 3],
        att_rates: [f64; 3],
    ) {
        let r = self.refs.at(t0);
        self.x.reset();
        self.y.reset();
        self.altitude.reset(ch.q[2], ch.qd[2], r[2]);
        self.roll.reset(att[0], att_rates[0], att[0]);
        self.pitch.reset(att[1], att_rates[1], att[1]);
        self.yaw.reset(ch.q[3], att_rates[2], r[3]);
        self.last_refs = r;
    }

    /// Replaces the reference of target `k` (`[x, y, h, ψ]`: 0..4) with
    /// `f` from the next update on (its rate is `f`'s symbolic derivative).
    /// The loops keep their states (a step in the reference is a step in
    /// the error, as a formula with a jump would give).
    ///
    /// # Errors
    /// `k` out of range, or `f`'s derivative cannot be formed.
    pub fn set_reference(&mut self, k: usize, f: Formula) -> Result<(), ReferenceError> {
        let rate = f.checked_derivative()?;
        let (Some(v), Some(r)) = (self.refs.value.get_mut(k), self.refs.rate.get_mut(k)) else {
            return Err(ReferenceError::NoTarget(k));
        };
        *v = f;
        *r = rate;
        Ok(())
    }

    /// The references `[x, y, h, ψ]` used at the last update.
    pub fn references(&self) -> [f64; 4] {
        self.last_refs
    }

    /// One control period at time `t`: own channels `ch` and attitude
    /// `att = [φ, θ, ψ]`; returns the commanded thrust and torques.
    #[inline]
    pub fn update(&mut self, t: f64, ch: &super::ChannelSample, att: [f64; 3]) -> Wrench {
        self.update_sc(t, ch, att, crate::math::sin_cos(att[2]))
    }

    /// [`Leader::update`] with `(sin ψ, cos ψ)` of `att[2]` given (the
    /// simulation already has them); the same numbers.
    #[inline]
    pub(crate) fn update_sc(
        &mut self,
        t: f64,
        ch: &super::ChannelSample,
        att: [f64; 3],
        psi_sc: (f64, f64),
    ) -> Wrench {
        let r = self.refs.at(t);
        self.last_refs = r;
        let rd0 = self.refs.rate[0].eval(t);
        let rd1 = self.refs.rate[1].eval(t);
        let ux = self.x.update(self.dt, r[0] - ch.q[0], rd0 - ch.qd[0]);
        let uy = self.y.update(self.dt, r[1] - ch.q[1], rd1 - ch.qd[1]);
        let (phi_d, theta_d) = tilt_from_acceleration_sc(ux, uy, psi_sc, self.g, self.max_tilt);
        let l = &self.limits;
        // The four channels are independent: updated together (same numbers
        // as one after the other, a shorter critical path).
        let [u_h, u_phi, u_theta, u_psi] = Iadrc::update_all(
            [
                &mut self.altitude,
                &mut self.roll,
                &mut self.pitch,
                &mut self.yaw,
            ],
            [r[2], phi_d, theta_d, r[3]],
            [ch.q[2], att[0], att[1], att[2]],
        );
        let ft = l.clamp_thrust(u_h);
        self.altitude.set_applied(ft);
        let tx = l.clamp_torque(0, u_phi);
        self.roll.set_applied(tx);
        let ty = l.clamp_torque(1, u_theta);
        self.pitch.set_applied(ty);
        let tz = l.clamp_torque(2, u_psi);
        self.yaw.set_applied(tz);
        Wrench {
            ft,
            tau: [tx, ty, tz],
        }
    }
}

impl ControllerConfig for LeaderConfig {
    const KIND: &'static str = "leader";
    const DEFAULT_ROLE: Role = Role::Leader;

    fn parse(t: toml::Table, ctx: &ParseContext<'_>) -> Result<Self, ScenarioError> {
        let cp = ctx.field;
        let cfg: LeaderConfig = with_defaults(&LeaderConfig::default(), Some(&t), cp)?;
        check_limits(&cfg.limits, cp)?;
        check_iadrc(
            &[
                ("altitude", &cfg.altitude),
                ("roll", &cfg.roll),
                ("pitch", &cfg.pitch),
                ("yaw", &cfg.yaw),
            ],
            ctx.dt,
            cp,
        )?;
        cfg.x.validate("x").map_err(|e| control_field(e, cp, "x"))?;
        cfg.y.validate("y").map_err(|e| control_field(e, cp, "y"))?;
        ReferenceSet::new(&cfg.references)
            .map_err(|r| ScenarioError::field(format!("{cp}.references"), r))?;
        Ok(cfg)
    }

    fn describe(&self) -> &'static str {
        "leader (NLPID + IADRC cascade)"
    }

    type Runtime = Leader;

    fn build(&self, ctx: &BuildContext<'_>) -> Result<Leader, ControlError> {
        Leader::new(self, ctx.dt, ctx.vehicle.g)
    }
}

impl Controller for Leader {
    fn reset(&mut self, team: &TeamView<'_>, own: &OwnView<'_>) {
        Leader::reset(self, own.t, team.own(), own.att, own.att_rates());
    }

    #[inline]
    fn update(&mut self, team: &TeamView<'_>, own: &OwnView<'_>) -> Command {
        Command::Wrench(self.update_sc(own.t, team.own(), own.att, own.psi_sin_cos))
    }

    fn targets(&self) -> [f64; 4] {
        self.last_refs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilt_with_given_trig_is_bit_identical() {
        // `tilt_from_acceleration_sc` must stay a copy of
        // `control::tilt_from_acceleration`: same bits on a grid of inputs,
        // saturated ones included.
        let mut n = 0;
        for i in -12..=12 {
            for j in -12..=12 {
                for k in -8..=8 {
                    let (ux, uy, psi) = (0.9 * i as f64, 1.3 * j as f64, 0.41 * k as f64);
                    for max_tilt in [f64::INFINITY, 0.35] {
                        let a = super::super::tilt_from_acceleration(ux, uy, psi, 9.81, max_tilt);
                        let b = tilt_from_acceleration_sc(
                            ux,
                            uy,
                            crate::math::sin_cos(psi),
                            9.81,
                            max_tilt,
                        );
                        assert_eq!(a.0.to_bits(), b.0.to_bits(), "{ux} {uy} {psi}");
                        assert_eq!(a.1.to_bits(), b.1.to_bits(), "{ux} {uy} {psi}");
                        n += 1;
                    }
                }
            }
        }
        assert_eq!(n, 25 * 25 * 17 * 2);
    }
}
