//! The controller kinds a scenario file can name (`kind = "…"` in an agent's
//! `[agents.controller]` table), in one list.
//!
//! Each kind is a configuration type implementing [`ControllerConfig`] (its
//! file key, default role, parsing and validation, and how it builds its
//! runtime [`Controller`]). The `controllers!` invocation in `control/mod.rs`
//! turns the list of kinds into the [`ControllerSpec`] enum and its dispatch.
//!
//! Adding a controller: write its file in `control/` (the runtime type
//! implementing [`Controller`], the configuration implementing
//! [`ControllerConfig`]), then in `control/mod.rs` declare the module and add
//! one line to the `controllers!` list.

#[cfg(doc)]
use super::AgentController;
use super::controller::{BuildContext, Controller};
use super::iadrc::ControlError;
use super::{CommandLimits, ConsensusGains, ControllerSpec, IadrcParams};
use crate::scenario::{Role, ScenarioError};

/// What parsing a controller table needs from the rest of the scenario.
#[derive(Clone, Copy, Debug)]
pub struct ParseContext<'a> {
    /// Path of the table in the file, e.g. `agents[1].controller`.
    pub field: &'a str,
    /// Control period [s].
    pub dt: f64,
    /// The scenario's shared `[consensus]` gains (the followers' default).
    pub consensus: &'a ConsensusGains,
}

/// A controller kind: its configuration as validated from a file.
pub trait ControllerConfig: Sized {
    /// The value of `kind` that selects it.
    const KIND: &'static str;
    /// The role of an agent with this controller when the file gives none
    /// (a kind whose default is [`Role::Follower`] needs role follower).
    const DEFAULT_ROLE: Role;
    /// Parses and validates the table (without `kind`); errors name the field.
    fn parse(table: toml::Table, ctx: &ParseContext<'_>) -> Result<Self, ScenarioError>;
    /// A short description, e.g. `leader (NLPID + IADRC cascade)`.
    fn describe(&self) -> &'static str;
    /// The runtime controller's type.
    type Runtime: Controller;
    /// The runtime controller.
    fn build(&self, ctx: &BuildContext<'_>) -> Result<Self::Runtime, ControlError>;
}

/// Generates [`ControllerSpec`] (one variant per kind plus `None`) and its
/// dispatch from the list of kinds (invoked once, in `control/mod.rs`).
macro_rules! controllers {
    ($($variant:ident($config:ty)),+ $(,)?) => {
        /// The controller of one agent, as validated from the file.
        #[derive(Clone, Debug, PartialEq)]
        pub enum ControllerSpec {
            /// No controller: zero thrust and torques.
            None,
            $(
                #[doc = concat!("`kind = \"", stringify!($variant), "\"`: see [`", stringify!($config), "`].")]
                $variant(Box<$config>),
            )+
        }

        impl ControllerSpec {
            /// The file keys of all kinds, in list order.
            pub const KINDS: &'static [&'static str] = &[$(<$config as $crate::control::ControllerConfig>::KIND),+];

            /// Parses the table of kind `kind`; `None` for an unknown kind.
            pub fn parse(
                kind: &str,
                table: toml::Table,
                ctx: &$crate::control::ParseContext<'_>,
            ) -> Option<Result<Self, $crate::scenario::ScenarioError>> {
                $(
                    if kind == <$config as $crate::control::ControllerConfig>::KIND {
                        return Some(
                            <$config as $crate::control::ControllerConfig>::parse(table, ctx)
                                .map(|c| ControllerSpec::$variant(Box::new(c))),
                        );
                    }
                )+
                None
            }

            /// Short name of the kind.
            pub fn kind(&self) -> &'static str {
                match self {
                    ControllerSpec::None => "none",
                    $(ControllerSpec::$variant(c) => c.describe(),)+
                }
            }

            /// The role an agent with this controller takes by default.
            pub fn default_role(&self) -> $crate::scenario::Role {
                match self {
                    ControllerSpec::None => $crate::scenario::Role::Solo,
                    $(ControllerSpec::$variant(_) => <$config as $crate::control::ControllerConfig>::DEFAULT_ROLE,)+
                }
            }

            /// The runtime controller.
            pub fn build(&self, ctx: &$crate::control::BuildContext<'_>) -> Result<AgentController, $crate::control::ControlError> {
                Ok(match self {
                    ControllerSpec::None => AgentController::Idle($crate::control::Idle),
                    $(ControllerSpec::$variant(c) => AgentController::$variant(Box::new(c.build(ctx)?)),)+
                })
            }
        }

        /// An agent's runtime controller: one of the kinds, dispatched
        /// statically (the stepping loop's calls inline), or a user's own.
        #[derive(Debug)]
        pub enum AgentController {
            /// No controller.
            Idle($crate::control::Idle),
            $(
                #[doc = concat!("Built from [`", stringify!($config), "`].")]
                $variant(Box<<$config as $crate::control::ControllerConfig>::Runtime>),
            )+
            /// A controller from outside the library.
            Custom(Box<dyn $crate::control::Controller>),
        }

        impl AgentController {
            /// Prefetches the controller's state (its own heap block, read
            /// by its next update; see `crate::prefetch`).
            #[inline(always)]
            pub(crate) fn prefetch_state(&self) {
                match self {
                    AgentController::Idle(_) => {}
                    $(AgentController::$variant(c) => $crate::prefetch::prefetch(c.as_ref()),)+
                    AgentController::Custom(c) => $crate::prefetch::prefetch(c.as_ref()),
                }
            }
        }

        impl $crate::control::Controller for AgentController {
            #[inline]
            fn reset(&mut self, team: &$crate::control::TeamView<'_>, own: &$crate::control::OwnView<'_>) {
                match self {
                    AgentController::Idle(c) => c.reset(team, own),
                    $(AgentController::$variant(c) => $crate::control::Controller::reset(c.as_mut(), team, own),)+
                    AgentController::Custom(c) => c.reset(team, own),
                }
            }

            #[inline]
            fn update(&mut self, team: &$crate::control::TeamView<'_>, own: &$crate::control::OwnView<'_>) -> $crate::control::Command {
                match self {
                    AgentController::Idle(c) => c.update(team, own),
                    $(AgentController::$variant(c) => $crate::control::Controller::update(c.as_mut(), team, own),)+
                    AgentController::Custom(c) => c.update(team, own),
                }
            }

            #[inline]
            fn targets(&self) -> [f64; 4] {
                match self {
                    AgentController::Idle(c) => c.targets(),
                    $(AgentController::$variant(c) => $crate::control::Controller::targets(c.as_ref()),)+
                    AgentController::Custom(c) => c.targets(),
                }
            }
        }
    };
}
pub(crate) use controllers;

impl ControllerSpec {
    /// Parses an agent's `controller` table (with its `kind`).
    pub fn from_table(
        mut table: toml::Table,
        ctx: &ParseContext<'_>,
    ) -> Result<Self, ScenarioError> {
        let cp = ctx.field;
        let kind = match table.remove("kind") {
            Some(toml::Value::String(s)) => s,
            Some(_) => {
                return Err(ScenarioError::field(
                    format!("{cp}.kind"),
                    "must be a string",
                ));
            }
            None => {
                return Err(ScenarioError::field(
                    format!("{cp}.kind"),
                    format!("missing: one of {}", Self::KINDS.join(", ")),
                ));
            }
        };
        Self::parse(&kind, table, ctx).unwrap_or_else(|| {
            let (last, rest) = Self::KINDS.split_last().expect("at least one kind");
            Err(ScenarioError::field(
                format!("{cp}.kind"),
                format!(
                    "unknown kind `{kind}`, expected {} or {last}",
                    rest.join(", ")
                ),
            ))
        })
    }
}

/// Checks command limits, naming `prefix.limits.<field>`.
pub(crate) fn check_limits(l: &CommandLimits, prefix: &str) -> Result<(), ScenarioError> {
    l.validate()
        .map_err(|e| ScenarioError::field(format!("{prefix}.limits.{}", e.field()), e.to_string()))
}

/// Maps a controller-parameter error to the field it names in the file.
pub(crate) fn control_field(e: ControlError, cp: &str, channel: &str) -> ScenarioError {
    match e {
        ControlError::InvalidParameter {
            name,
            value,
            requirement,
        } => {
            let rest = name
                .strip_prefix("iadrc.")
                .map_or(name.clone(), |r| format!("{channel}.{r}"));
            ScenarioError::field(
                format!("{cp}.{rest}"),
                format!("is {value}, must be {requirement}"),
            )
        }
        other => ScenarioError::field(format!("{cp}.{channel}"), other.to_string()),
    }
}

/// Builds each IADRC channel once to check its parameters.
pub(crate) fn check_iadrc(
    channels: &[(&str, &IadrcParams)],
    dtc: f64,
    cp: &str,
) -> Result<(), ScenarioError> {
    for (ch, p) in channels {
        crate::control::Iadrc::new(p, dtc).map_err(|e| control_field(e, cp, ch))?;
    }
    Ok(())
}

/// Checks that the eight consensus gains are finite, naming `prefix.<gain>`.
pub(crate) fn check_gains(g: &ConsensusGains, prefix: &str) -> Result<(), ScenarioError> {
    for (name, v) in ConsensusGains::NAMES.iter().zip(g.as_array()) {
        if !v.is_finite() {
            return Err(ScenarioError::field(
                format!("{prefix}.{name}"),
                format!("must be finite, got {v}"),
            ));
        }
    }
    Ok(())
}
