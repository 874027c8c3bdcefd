//! The followers' controller, Figure 6: consensus laws for x and y
//! (Eq. 26, with the local damping of Eq. 25), altitude (Eq. 29, applied to
//! h = −z) and yaw (Eq. 32), and local IADRCs on φ and θ only.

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
}

impl Default for FollowerConfig {
    fn default() -> Self {
        FollowerConfig {
            gains: ConsensusGains::paper(),
            roll: IadrcParams::paper_roll(),
            pitch: IadrcParams::paper_pitch(),
            limits: CommandLimits::default(),
        }
    }
}

/// Runtime state of one follower.
#[derive(Clone, Debug)]
pub struct Follower {
    gains: ConsensusGains,
    roll: Iadrc,
    pitch: Iadrc,
    limits: CommandLimits,
    max_tilt: f64,
    m: f64,
    g: f64,
    last_target: [f64; 4],
}

/// Consensus sums of the viewing agent i for the four channels: the position
/// term Σⱼ ℓᵢⱼ[(qᵢ − ρᵢ) − (qⱼ − ρⱼ)] (intended law) or Σⱼ ℓᵢⱼ(qᵢ − qⱼ − ρᵢ)
/// (printed law, summed over all j including i with ℓᵢᵢ = d_in(i)), and
/// the rate term Σⱼ ℓᵢⱼ(q̇ᵢ − q̇ⱼ), over what i receives (Eqs. 26, 29, 32).
/// Both are −(L·)ᵢ forms: negative feedback.
#[inline]
pub fn consensus_sums(view: &TeamView<'_>) -> ([f64; 4], [f64; 4]) {
    let me = view.own();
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
    (pos, rate)
}

impl Follower {
    /// Builds the follower for control period `dt`, mass `m`, gravity `g`.
    pub fn new(cfg: &FollowerConfig, dt: f64, m: f64, g: f64) -> Result<Self, ControlError> {
        Ok(Follower {
            gains: cfg.gains,
            roll: Iadrc::new(&cfg.roll, dt)?,
            pitch: Iadrc::new(&cfg.pitch, dt)?,
            limits: cfg.limits.clone(),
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

    /// One control period: consensus sums over what the follower receives,
    /// then the laws of Eqs. (26), (29), (32) and the local attitude IADRCs.
    #[inline]
    fn control(&mut self, view: &TeamView<'_>, att: [f64; 3], psi_sc: (f64, f64)) -> Wrench {
        let k = &self.gains;
        let (pos, rate) = consensus_sums(view);
        let me = view.own();
        // Eq. (26): U = −k q̇ + 𝒦 Σ ℓᵢⱼ(...)
        let ux = -k.k_x * me.qd[0] + k.K_x * pos[0];
        let uy = -k.k_y * me.qd[1] + k.K_y * pos[1];
        // Eq. (29) on h: f_t = Σ ℓᵢⱼ(𝒦_z1 Δh + 𝒦_z2 Δḣ).
        let mut ft = k.K_z1 * pos[2] + k.K_z2 * rate[2];
        if k.gravity_feedforward {
            ft += self.m * self.g / (att[0].cos() * att[1].cos());
        }
        // Eq. (32): τ_z = Σ ℓᵢⱼ(𝒦_ψ1 Δψ + 𝒦_ψ2 Δr).
        let tz = k.K_psi1 * pos[3] + k.K_psi2 * rate[3];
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
