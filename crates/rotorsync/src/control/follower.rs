//! The followers' controller, Figure 6: consensus laws for x and y
//! (Eq. 26, with the local damping of Eq. 25), altitude (Eq. 29, applied to
//! h = −z) and yaw (Eq. 32), and local IADRCs on φ and θ only.
//!
//! Beyond the paper, an optional [`ConsensusSaturation`] bounds the
//! consensus terms so a swarm can gather from tens of metres with the
//! paper's gains; its saturation functions ([`saturate_norm`],
//! [`bound_commanded_speed`], [`bound_climb_term`]) are in this file, next
//! to the laws they modify.

use super::controller::{BuildContext, Command, Controller, OwnView, TeamView};
use super::iadrc::ControlError;
use super::leader::tilt_from_acceleration_sc;
use super::registry::{ControllerConfig, ParseContext, check_gains, check_iadrc, check_limits};
use super::{CommandLimits, Iadrc, IadrcParams};
use crate::formation::FormationLaw;
use crate::model::Wrench;
use crate::scenario::{Role, ScenarioError, with_defaults};
use serde::{Deserialize, Serialize};

/// The eight consensus gains of Table 7 (and options of the laws).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct ConsensusGains {
    /// Local velocity damping k_x of Eq. (25) [1/s].
    pub k_x: f64,
    /// Consensus gain 𝒦_x of Eq. (26) [1/s²].
    pub K_x: f64,
    /// Local velocity damping k_y [1/s].
    pub k_y: f64,
    /// Consensus gain 𝒦_y [1/s²].
    pub K_y: f64,
    /// Altitude position gain 𝒦_z1 of Eq. (29) [N/m].
    pub K_z1: f64,
    /// Altitude velocity gain 𝒦_z2 of Eq. (29) [N·s/m] (printed twice as "𝒦_z1" in Table 7).
    pub K_z2: f64,
    /// Yaw angle gain 𝒦_ψ1 of Eq. (32) [N·m/rad].
    pub K_psi1: f64,
    /// Yaw rate gain 𝒦_ψ2 of Eq. (32) [N·m·s/rad].
    pub K_psi2: f64,
    /// Add m·g/(cφ cθ) to the follower's thrust (off in the paper).
    #[serde(default)]
    pub gravity_feedforward: bool,
}

impl Default for ConsensusGains {
    fn default() -> Self {
        Self::paper()
    }
}

impl ConsensusGains {
    /// Table 7 ([`crate::paper::CONSENSUS_GAINS`]).
    pub fn paper() -> Self {
        crate::paper::CONSENSUS_GAINS
    }

    /// The eight gains in Table 7's order.
    pub fn as_array(&self) -> [f64; 8] {
        [
            self.k_x,
            self.K_x,
            self.k_y,
            self.K_y,
            self.K_z1,
            self.K_z2,
            self.K_psi1,
            self.K_psi2,
        ]
    }

    /// Names of the gains in Table 7's order.
    pub const NAMES: [&'static str; 8] = [
        "k_x", "K_x", "k_y", "K_y", "K_z1", "K_z2", "K_psi1", "K_psi2",
    ];
}

/// Configuration of a follower (`kind = "follower"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FollowerConfig {
    /// Gains of this follower (the scenario's `[consensus]` where absent).
    pub gains: ConsensusGains,
    /// Local roll IADRC (the leader's, Tables 3–5).
    pub roll: IadrcParams,
    /// Local pitch IADRC.
    pub pitch: IadrcParams,
    /// Optional command limits.
    #[serde(default)]
    pub limits: CommandLimits,
    /// Optional saturation of the consensus terms (none: the paper's laws).
    #[serde(default)]
    pub saturation: ConsensusSaturation,
}

impl Default for FollowerConfig {
    fn default() -> Self {
        FollowerConfig {
            gains: ConsensusGains::paper(),
            roll: IadrcParams::paper_roll(),
            pitch: IadrcParams::paper_pitch(),
            limits: CommandLimits::default(),
            saturation: ConsensusSaturation::default(),
        }
    }
}

/// Bounds on the followers' consensus terms (`saturation = { … }` in a
/// follower controller), for gathering from far apart with the paper's
/// gains; each optional, none by default. An addition to the paper, whose
/// laws are linear in the errors: with agents tens of metres from their
/// slots they command virtual accelerations of tens of m/s² and kilonewtons
/// of thrust, the tilt saturates and the swarm diverges.
///
/// Every bound is the identity while it is not reached, so a follower whose
/// errors stay within its bounds computes exactly the paper's law, with the
/// same floating-point operations: without this table, or with bounds never
/// reached, results are bit-identical to the unbounded laws.
///
/// In the order they are applied in a control period (Σ is a consensus
/// position sum Σⱼ ℓᵢⱼ[(qᵢ − ρᵢ) − (qⱼ − ρⱼ)], see [`consensus_sums`]):
///
/// 1. `max_speed` on the position terms of Eq. (26), [`bound_commanded_speed`]:
///    U = −k q̇ + 𝒦 Σ is −k (q̇ − v_c) with v_c = (𝒦_x Σ_x / k_x, 𝒦_y Σ_y / k_y),
///    the velocity at which the damping balances the consensus pull. The
///    vector (𝒦_x Σ_x, 𝒦_y Σ_y) is scaled down so that |v_c| ≤ `max_speed`:
///    a bounded-velocity gathering, each agent's terminal ground speed is at
///    most `max_speed` however far it starts.
/// 2. `max_accel` on U = (U_x, U_y) of Eq. (26), [`saturate_norm`]: |U| ≤
///    `max_accel`, direction kept, before U is turned into φ_d, θ_d: it
///    bounds the tilt, not the speed (the agent speeds up until the damping
///    balances the pull, at |v_c|). The two are complementary: with
///    `max_speed` alone the pull still reaches k·`max_speed` at the start
///    (12 m/s² at 3 m/s with Table 7's k), beyond g.
/// 3. `max_climb_rate` on the position term of Eq. (29), [`bound_climb_term`]:
///    f_t = 𝒦_z1 Σ_h + 𝒦_z2 Σ_ḣ = 𝒦_z2 · (Σ_ḣ + (𝒦_z1/𝒦_z2) Σ_h), with
///    Σ_ḣ = Σⱼ aᵢⱼ(ḣⱼ − ḣᵢ) = −dᵢ (ḣᵢ − ḣ̄ᵢ), dᵢ = Σⱼ aᵢⱼ the in-degree and
///    ḣ̄ᵢ the weighted mean climb rate of what i receives. The thrust vanishes
///    when ḣᵢ − ḣ̄ᵢ = (𝒦_z1/𝒦_z2) Σ_h / dᵢ: that is the relative climb rate
///    the law commands. Clamping the position term 𝒦_z1 Σ_h to
///    ±𝒦_z2 dᵢ `max_climb_rate` bounds it to ±`max_climb_rate`; the rate
///    term 𝒦_z2 Σ_ḣ is left as it is (it is the damping).
///
/// Thrust itself is bounded by the existing `limits.thrust` clamp, applied
/// after these (with `max_climb_rate` the follower needs far less of it).
///
/// Why a norm bound and not a bound per axis for the horizontal vectors: a
/// per-axis clamp changes the direction of the vector it clips (an agent far
/// off along a diagonal would be sent along 45° instead of towards its
/// slot, and bend its path as the other axis comes within the bound), it
/// lets the diagonal reach √2 times the bound, and it depends on the axes
/// of the inertial frame, while the tilt a virtual acceleration asks for
/// and the speed of an agent do not. The norm bound keeps the direction of
/// the consensus pull and is the same in every horizontal frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsensusSaturation {
    /// Largest |(U_x, U_y)| of Eq. (26) [m/s²]; positive, finite.
    pub max_accel: Option<f64>,
    /// Largest speed the position terms of Eq. (26) command, |v_c| [m/s];
    /// positive, finite; needs positive k_x, k_y.
    pub max_speed: Option<f64>,
    /// Largest relative climb rate |ḣᵢ − ḣ̄ᵢ| the position term of Eq. (29)
    /// commands [m/s]; positive, finite; needs a positive K_z2.
    pub max_climb_rate: Option<f64>,
}

impl ConsensusSaturation {
    /// Checks the bounds against the follower's `gains`; the first problem,
    /// naming its field.
    pub fn validate(&self, gains: &ConsensusGains) -> Result<(), SaturationError> {
        for (field, v) in [
            ("max_accel", self.max_accel),
            ("max_speed", self.max_speed),
            ("max_climb_rate", self.max_climb_rate),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(SaturationError::NotPositive { field, value: v });
            }
        }
        if self.max_speed.is_some() {
            for (gain, v) in [("k_x", gains.k_x), ("k_y", gains.k_y)] {
                if v <= 0.0 {
                    return Err(SaturationError::NeedsGain {
                        field: "max_speed",
                        gain,
                        value: v,
                    });
                }
            }
        }
        if self.max_climb_rate.is_some() && gains.K_z2 <= 0.0 {
            return Err(SaturationError::NeedsGain {
                field: "max_climb_rate",
                gain: "K_z2",
                value: gains.K_z2,
            });
        }
        Ok(())
    }
}

/// Why [`ConsensusSaturation::validate`] refuses a bound: the field (its key
/// in a `saturation` table, see [`SaturationError::field`]) and the reason.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum SaturationError {
    /// A bound that is not positive and finite.
    #[error("must be positive and finite, got {value}")]
    NotPositive {
        /// Key of the bound.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A bound whose construction divides by a gain that is not positive.
    #[error("needs a positive gain {gain}, got {gain} = {value}")]
    NeedsGain {
        /// Key of the bound.
        field: &'static str,
        /// Name of the gain (`k_x`, `k_y`, `K_z2`).
        gain: &'static str,
        /// Its value.
        value: f64,
    },
}

impl SaturationError {
    /// Key of the refused bound in a `saturation` table.
    pub fn field(&self) -> &'static str {
        match self {
            SaturationError::NotPositive { field, .. }
            | SaturationError::NeedsGain { field, .. } => field,
        }
    }
}

/// Saturation of a horizontal vector to Euclidean norm `max`, direction
/// kept: `v` itself (the same bits) when |v| ≤ `max`, else `v·max/|v|`.
/// Applied to the virtual acceleration (U_x, U_y) of Eq. (26)
/// (`saturation.max_accel`).
#[inline]
pub fn saturate_norm(v: [f64; 2], max: f64) -> [f64; 2] {
    let n = v[0].hypot(v[1]);
    if n > max {
        let s = max / n;
        [v[0] * s, v[1] * s]
    } else {
        v
    }
}

/// Bounded-velocity form of the position terms of Eq. (26)
/// (`saturation.max_speed`): `p` = (𝒦_x Σ_x, 𝒦_y Σ_y) and `k` = (k_x, k_y)
/// command the velocity v_c = (p_x/k_x, p_y/k_y) (where the local damping
/// −k q̇ balances them); `p` is scaled so that |v_c| ≤ `max_speed`, the
/// direction of v_c kept. `p` itself (the same bits) when |v_c| ≤
/// `max_speed`.
#[inline]
pub fn bound_commanded_speed(p: [f64; 2], k: [f64; 2], max_speed: f64) -> [f64; 2] {
    let n = (p[0] / k[0]).hypot(p[1] / k[1]);
    if n > max_speed {
        let s = max_speed / n;
        [p[0] * s, p[1] * s]
    } else {
        p
    }
}

/// Bounded climb rate of Eq. (29) (`saturation.max_climb_rate`): the
/// position term `f_pos` = 𝒦_z1 Σ_h (in N) clamped to ±𝒦_z2·dᵢ·`max_climb_rate`
/// (`k_z2` = 𝒦_z2, `degree` = dᵢ = Σⱼ aᵢⱼ), so that the relative climb rate
/// at which the rate term 𝒦_z2 Σⱼ aᵢⱼ(ḣⱼ − ḣᵢ) cancels it,
/// ḣᵢ − ḣ̄ᵢ = f_pos/(𝒦_z2 dᵢ), stays within ±`max_climb_rate` (derivation
/// on [`ConsensusSaturation`]). `f_pos` itself (the same bits) within the
/// bound.
#[inline]
pub fn bound_climb_term(f_pos: f64, k_z2: f64, degree: f64, max_climb_rate: f64) -> f64 {
    let b = k_z2 * degree * max_climb_rate;
    if f_pos > b {
        b
    } else if f_pos < -b {
        -b
    } else {
        f_pos
    }
}

/// Runtime state of one follower.
#[derive(Clone, Debug)]
pub struct Follower {
    gains: ConsensusGains,
    roll: Iadrc,
    pitch: Iadrc,
    limits: CommandLimits,
    saturation: ConsensusSaturation,
    max_tilt: f64,
    m: f64,
    g: f64,
    last_target: [f64; 4],
}

/// Consensus sums of the viewing agent i for the four channels: the position
/// term Σⱼ ℓᵢⱼ[(qᵢ − ρᵢ) − (qⱼ − ρⱼ)] (intended law) or Σⱼ ℓᵢⱼ(qᵢ − qⱼ − ρᵢ)
/// (printed law, summed over all j including i with ℓᵢᵢ = d_in(i)), and
/// the rate term Σⱼ ℓᵢⱼ(q̇ᵢ − q̇ⱼ), over what i receives (Eqs. 26, 29, 32),
/// and i's in-degree dᵢ = Σⱼ aᵢⱼ. Both sums are −(L·)ᵢ forms: negative
/// feedback. The own sample qᵢ, q̇ᵢ, ρᵢ is [`TeamView::consensus_own`] (the
/// current one but under a network's `uniform` delay model).
#[inline]
pub fn consensus_sums(view: &TeamView<'_>) -> ([f64; 4], [f64; 4], f64) {
    let me = view.consensus_own();
    let law = view.law();
    let mut pos = [0.0; 4];
    let mut rate = [0.0; 4];
    let mut degree = 0.0;
    for (other, a) in view.in_neighbours() {
        degree += a;
        for c in 0..4 {
            // ℓᵢⱼ = −a_ij for j ≠ i.
            let diff = match law {
                FormationLaw::Intended => (me.q[c] - me.rho[c]) - (other.q[c] - other.rho[c]),
                FormationLaw::Printed => me.q[c] - other.q[c] - me.rho[c],
            };
            pos[c] -= a * diff;
            rate[c] -= a * (me.qd[c] - other.qd[c]);
        }
    }
    if law == FormationLaw::Printed {
        // The j = i term: ℓᵢᵢ (qᵢ − qᵢ − ρᵢ) = −d_in(i) ρᵢ.
        for (p, rho) in pos.iter_mut().zip(me.rho) {
            *p -= degree * rho;
        }
    }
    (pos, rate, degree)
}

impl Follower {
    /// Builds the follower for control period `dt`, mass `m`, gravity `g`.
    pub fn new(cfg: &FollowerConfig, dt: f64, m: f64, g: f64) -> Result<Self, ControlError> {
        Ok(Follower {
            gains: cfg.gains,
            roll: Iadrc::new(&cfg.roll, dt)?,
            pitch: Iadrc::new(&cfg.pitch, dt)?,
            limits: cfg.limits.clone(),
            saturation: cfg.saturation,
            max_tilt: cfg
                .limits
                .max_tilt_deg
                .map_or(f64::INFINITY, f64::to_radians),
            m,
            g,
            last_target: [f64::NAN; 4],
        })
    }

    /// Resets the local IADRCs to the initial attitude.
    pub fn reset(&mut self, att: [f64; 3], att_rates: [f64; 3]) {
        self.roll.reset(att[0], att_rates[0], att[0]);
        self.pitch.reset(att[1], att_rates[1], att[1]);
    }

    /// The consensus laws at one control instant: the virtual accelerations
    /// (U_x, U_y) of Eq. (26), the thrust of Eq. (29) (before the gravity
    /// feed-forward and the thrust clamp) and the yaw torque of Eq. (32)
    /// (before the torque clamp), with the optional [`ConsensusSaturation`].
    #[inline]
    fn laws(&self, view: &TeamView<'_>) -> ([f64; 2], f64, f64) {
        let k = &self.gains;
        let sat = &self.saturation;
        let (pos, rate, degree) = consensus_sums(view);
        let me = view.own();
        // Eq. (26): U = −k q̇ + 𝒦 Σ ℓᵢⱼ(...)
        let mut pull = [k.K_x * pos[0], k.K_y * pos[1]];
        if let Some(v) = sat.max_speed {
            pull = bound_commanded_speed(pull, [k.k_x, k.k_y], v);
        }
        let mut u = [-k.k_x * me.qd[0] + pull[0], -k.k_y * me.qd[1] + pull[1]];
        if let Some(a) = sat.max_accel {
            u = saturate_norm(u, a);
        }
        // Eq. (29) on h: f_t = Σ ℓᵢⱼ(𝒦_z1 Δh + 𝒦_z2 Δḣ).
        let mut lift = k.K_z1 * pos[2];
        if let Some(w) = sat.max_climb_rate {
            lift = bound_climb_term(lift, k.K_z2, degree, w);
        }
        let ft = lift + k.K_z2 * rate[2];
        // Eq. (32): τ_z = Σ ℓᵢⱼ(𝒦_ψ1 Δψ + 𝒦_ψ2 Δr).
        let tz = k.K_psi1 * pos[3] + k.K_psi2 * rate[3];
        (u, ft, tz)
    }

    /// One control period: consensus sums over what the follower receives,
    /// then the laws of Eqs. (26), (29), (32) ([`Follower::laws`]) and the
    /// local attitude IADRCs.
    #[inline]
    fn control(&mut self, view: &TeamView<'_>, att: [f64; 3], psi_sc: (f64, f64)) -> Wrench {
        let ([ux, uy], mut ft, tz) = self.laws(view);
        if self.gains.gravity_feedforward {
            ft += self.m * self.g / (att[0].cos() * att[1].cos());
        }
        let (phi_d, theta_d) = tilt_from_acceleration_sc(ux, uy, psi_sc, self.g, self.max_tilt);
        let l = &self.limits;
        let [u_phi, u_theta] = Iadrc::update_all(
            [&mut self.roll, &mut self.pitch],
            [phi_d, theta_d],
            [att[0], att[1]],
        );
        let tx = l.clamp_torque(0, u_phi);
        self.roll.set_applied(tx);
        let ty = l.clamp_torque(1, u_theta);
        self.pitch.set_applied(ty);
        Wrench {
            ft: l.clamp_thrust(ft),
            tau: [tx, ty, l.clamp_torque(2, tz)],
        }
    }
}

impl ControllerConfig for FollowerConfig {
    const KIND: &'static str = "follower";
    const DEFAULT_ROLE: Role = Role::Follower;

    fn parse(t: toml::Table, ctx: &ParseContext<'_>) -> Result<Self, ScenarioError> {
        let cp = ctx.field;
        let base = FollowerConfig {
            gains: *ctx.consensus,
            ..FollowerConfig::default()
        };
        let cfg: FollowerConfig = with_defaults(&base, Some(&t), cp)?;
        check_limits(&cfg.limits, cp)?;
        check_gains(&cfg.gains, &format!("{cp}.gains"))?;
        cfg.saturation.validate(&cfg.gains).map_err(|e| {
            ScenarioError::field(format!("{cp}.saturation.{}", e.field()), e.to_string())
        })?;
        check_iadrc(&[("roll", &cfg.roll), ("pitch", &cfg.pitch)], ctx.dt, cp)?;
        Ok(cfg)
    }

    fn describe(&self) -> &'static str {
        "follower (consensus)"
    }

    type Runtime = Follower;

    fn build(&self, ctx: &BuildContext<'_>) -> Result<Follower, ControlError> {
        Follower::new(self, ctx.dt, ctx.vehicle.m, ctx.vehicle.g)
    }
}

impl Controller for Follower {
    fn reset(&mut self, _: &TeamView<'_>, own: &OwnView<'_>) {
        Follower::reset(self, own.att, own.att_rates());
    }

    #[inline]
    fn update(&mut self, team: &TeamView<'_>, own: &OwnView<'_>) -> Command {
        let w = self.control(team, own.att, own.psi_sin_cos);
        if let Some(lt) = team.leader() {
            // The consensus target shown in traces: the leader's position
            // plus the relative offset.
            let me = team.own();
            self.last_target = std::array::from_fn(|c| lt.q[c] - lt.rho[c] + me.rho[c]);
        }
        Command::Wrench(w)
    }

    fn targets(&self) -> [f64; 4] {
        self.last_target
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ChannelSample;
    use crate::graph::Digraph;

    /// Bits of a vector, for exact comparisons.
    fn bits<const N: usize>(v: [f64; N]) -> [u64; N] {
        v.map(f64::to_bits)
    }

    /// Angle between two plane vectors [rad].
    fn angle(a: [f64; 2], b: [f64; 2]) -> f64 {
        (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1])
    }

    #[test]
    fn norm_bound_keeps_the_direction_and_reaches_the_bound() {
        for (v, max) in [
            ([30.0, 40.0], 3.0),
            ([-1e3, 2.5], 0.5),
            ([0.0, -7.0], 2.0),
            ([1e-3, -4e-3], 1e-3),
        ] {
            let s = saturate_norm(v, max);
            let n = s[0].hypot(s[1]);
            assert!(
                (n - max).abs() <= 4.0 * f64::EPSILON * max,
                "{v:?}: |s| = {n}"
            );
            assert!(angle(v, s).abs() <= 1e-15, "{v:?} turned to {s:?}");
        }
    }

    #[test]
    fn bounds_are_the_identity_inside() {
        for v in [[3.0, 4.0], [-0.1, 0.2], [0.0, 0.0], [1e-300, -1e-300]] {
            // On the bound (|(3, 4)| = 5) and inside it: the same bits.
            assert_eq!(bits(saturate_norm(v, 5.0)), bits(v));
            assert_eq!(bits(bound_commanded_speed(v, [1.0, 0.8], 6.25)), bits(v));
        }
        for f in [0.0, 1.0, -1.0, 854.58, -854.58] {
            assert_eq!(bound_climb_term(f, 427.29, 2.0, 1.0).to_bits(), f.to_bits());
        }
    }

    #[test]
    fn speed_bound_caps_the_commanded_velocity_in_its_direction() {
        let g = ConsensusGains::paper();
        let k = [g.k_x, g.k_y];
        for sum in [[10.0, -20.0], [-35.0, 1.0], [0.0, 50.0]] {
            let p = [g.K_x * sum[0], g.K_y * sum[1]];
            let vc = [p[0] / k[0], p[1] / k[1]];
            let b = bound_commanded_speed(p, k, 3.0);
            let vb = [b[0] / k[0], b[1] / k[1]];
            let n = vb[0].hypot(vb[1]);
            assert!((n - 3.0).abs() <= 1e-14, "{sum:?}: |v_c| = {n}");
            assert!(angle(vc, vb).abs() <= 1e-14, "{vc:?} turned to {vb:?}");
        }
    }

    #[test]
    fn climb_bound_is_reached_exactly() {
        let g = ConsensusGains::paper();
        for (d, w) in [(1.0, 1.0), (2.0, 0.5), (3.5, 2.0)] {
            for sign in [1.0, -1.0] {
                let lift = bound_climb_term(sign * g.K_z1 * 30.0, g.K_z2, d, w);
                // The relative climb rate at which the rate term
                // K_z2·Σ a(ḣⱼ − ḣᵢ) = −K_z2·d·(ḣᵢ − ḣ̄) cancels the bounded lift.
                let rel = lift / (g.K_z2 * d);
                assert!(
                    (rel - sign * w).abs() <= 2.0 * f64::EPSILON * w,
                    "{rel} vs {w}"
                );
                assert_eq!(lift, sign * g.K_z2 * d * w);
            }
        }
    }

    /// A deterministic generator of test values.
    struct Lcg(u64);

    impl Lcg {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    /// A random team of four: agent 0 the leader, 1–3 followers on a graph
    /// with unequal weights.
    fn team(r: &mut Lcg, spread: f64) -> Vec<ChannelSample> {
        (0..4)
            .map(|_| ChannelSample {
                q: std::array::from_fn(|_| r.uniform(-spread, spread)),
                qd: std::array::from_fn(|_| r.uniform(-2.0, 2.0)),
                rho: std::array::from_fn(|_| r.uniform(-3.0, 3.0)),
            })
            .collect()
    }

    fn graph() -> Digraph {
        Digraph::from_edges(
            4,
            &[
                (0, 1, 1.0),
                (2, 1, 0.5),
                (1, 2, 2.0),
                (3, 2, 1.0),
                (0, 3, 0.7),
                (1, 3, 1.3),
            ],
        )
        .unwrap()
    }

    fn follower(saturation: ConsensusSaturation) -> Follower {
        let cfg = FollowerConfig {
            saturation,
            ..FollowerConfig::default()
        };
        Follower::new(&cfg, 0.001, 0.964, 9.81).unwrap()
    }

    /// Eqs. (26), (29), (32) written out: U, f_t, τ_z of agent `i`.
    fn paper_law(team: &[ChannelSample], g: &Digraph, i: usize) -> ([f64; 2], f64, f64) {
        let k = ConsensusGains::paper();
        let me = &team[i];
        let mut pos = [0.0; 4];
        let mut rate = [0.0; 4];
        for (j, a) in g.neighbors_in(i) {
            let o = &team[j];
            for c in 0..4 {
                pos[c] -= a * ((me.q[c] - me.rho[c]) - (o.q[c] - o.rho[c]));
                rate[c] -= a * (me.qd[c] - o.qd[c]);
            }
        }
        (
            [
                -k.k_x * me.qd[0] + k.K_x * pos[0],
                -k.k_y * me.qd[1] + k.K_y * pos[1],
            ],
            k.K_z1 * pos[2] + k.K_z2 * rate[2],
            k.K_psi1 * pos[3] + k.K_psi2 * rate[3],
        )
    }

    #[test]
    fn without_bounds_or_within_them_the_laws_are_the_papers_bit_for_bit() {
        let g = graph();
        let mut r = Lcg(11);
        let none = follower(ConsensusSaturation::default());
        let loose = follower(ConsensusSaturation {
            max_accel: Some(1e9),
            max_speed: Some(1e9),
            max_climb_rate: Some(1e9),
        });
        let tight = follower(ConsensusSaturation {
            max_accel: Some(0.5),
            max_speed: Some(0.2),
            max_climb_rate: Some(0.1),
        });
        let mut reached = 0;
        for _ in 0..200 {
            let t = team(&mut r, 40.0);
            for i in 1..4 {
                let view = TeamView::new(i, &t, Some(&g), Some(0), FormationLaw::Intended);
                let (u, ft, tz) = paper_law(&t, &g, i);
                for f in [&none, &loose] {
                    let (fu, fft, ftz) = f.laws(&view);
                    assert_eq!(bits(fu), bits(u));
                    assert_eq!(fft.to_bits(), ft.to_bits());
                    assert_eq!(ftz.to_bits(), tz.to_bits());
                }
                // Tight bounds hold, and change the command (the test
                // above is not vacuous).
                let (tu, tft, ttz) = tight.laws(&view);
                assert!(tu[0].hypot(tu[1]) <= 0.5 * (1.0 + 1e-15));
                assert_eq!(ttz.to_bits(), tz.to_bits(), "yaw is not bounded");
                if bits(tu) != bits(u) && tft != ft {
                    reached += 1;
                }
            }
        }
        assert!(reached > 500, "tight bounds reached {reached} of 600 times");
    }

    #[test]
    fn unreached_bounds_give_the_same_wrenches_over_many_periods() {
        // Whole control periods (tilt mapping, IADRCs, clamps) of two
        // followers, one without bounds, one with bounds never reached.
        let g = graph();
        let mut r = Lcg(5);
        let mut a = follower(ConsensusSaturation::default());
        let mut b = follower(ConsensusSaturation {
            max_accel: Some(1e9),
            max_speed: Some(1e9),
            max_climb_rate: Some(1e9),
        });
        let state = [0.0; 16];
        for step in 0..500 {
            let t = team(&mut r, 0.5);
            let view = TeamView::new(2, &t, Some(&g), Some(0), FormationLaw::Intended);
            let att = [
                r.uniform(-0.2, 0.2),
                r.uniform(-0.2, 0.2),
                r.uniform(-3.0, 3.0),
            ];
            let own = OwnView {
                t: step as f64 * 1e-3,
                state: &state,
                att,
                psi_sin_cos: att[2].sin_cos(),
            };
            let (Command::Wrench(wa), Command::Wrench(wb)) =
                (a.update(&view, &own), b.update(&view, &own))
            else {
                panic!("a follower commands a wrench");
            };
            assert_eq!(wa.ft.to_bits(), wb.ft.to_bits(), "step {step}");
            assert_eq!(bits(wa.tau), bits(wb.tau), "step {step}");
        }
    }

    #[test]
    fn bounds_are_checked_with_the_field() {
        let g = ConsensusGains::paper();
        let bad = |s: ConsensusSaturation, gains: &ConsensusGains| {
            let e = s.validate(gains).unwrap_err();
            (e.field(), e.to_string())
        };
        assert_eq!(
            bad(
                ConsensusSaturation {
                    max_accel: Some(0.0),
                    ..Default::default()
                },
                &g
            ),
            (
                "max_accel",
                "must be positive and finite, got 0".to_string()
            )
        );
        assert_eq!(
            bad(
                ConsensusSaturation {
                    max_climb_rate: Some(f64::NAN),
                    ..Default::default()
                },
                &g
            )
            .0,
            "max_climb_rate"
        );
        let no_damping = ConsensusGains { k_y: 0.0, ..g };
        assert_eq!(
            bad(
                ConsensusSaturation {
                    max_speed: Some(2.0),
                    ..Default::default()
                },
                &no_damping
            ),
            (
                "max_speed",
                "needs a positive gain k_y, got k_y = 0".to_string()
            )
        );
        // Without max_speed, no damping is fine.
        assert!(
            ConsensusSaturation {
                max_accel: Some(2.0),
                ..Default::default()
            }
            .validate(&no_damping)
            .is_ok()
        );
    }
}
