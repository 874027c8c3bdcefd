//! # rotorsync
//!
//! Simulator and controller-tuning toolkit for swarms of quadrotors flying in
//! formation by consensus, after *Genetic Optimization-Based Consensus
//! Control of Multi-Agent 6-DoF UAV System* (Sensors 2020, 20(12), 3576).
//!
//! Data flows one way: scenario file ([`scenario`]) → validated
//! [`scenario::Scenario`] → [`sim::Simulation`] (plant [`model`], controllers
//! [`control`], graph [`graph`], formations [`formation`], stepped by
//! [`integrate`]; the links between agents [`network`]) → trace and
//! [`metrics`]. The tuner ([`tune`]) sits on top
//! and calls the simulation as a pure function `gains → objective`; studies
//! ([`study`]: grids, Monte Carlo, Latin hypercubes, Sobol points) run a
//! designed set of scenarios and summarise them.
//!
//! The library does no IO beyond parsing text it is given.

pub mod channel;
pub mod control;
pub mod formation;
pub mod graph;
pub mod integrate;
pub mod limits;
pub mod math;
pub mod metrics;
pub mod model;
pub mod network;
pub mod paper;
mod prefetch;
pub mod rng;
pub mod scenario;
pub mod signal;
pub mod sim;
pub mod study;
pub mod tune;

pub use channel::{Channel, PerChannel};
pub use limits::{Limit, Limits};
pub use scenario::{Scenario, ScenarioError};
pub use sim::{Outcome, Simulation, Trace};
