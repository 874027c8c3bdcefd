//! Every integration test of this crate in one binary: one link and one
//! codegen of the shared dependencies instead of one per file (the
//! suite's build time). `cargo test --release --test suite NAME::` runs
//! one file's tests.

#[path = "../common/mod.rs"]
mod common;
#[path = "../common/swarm.rs"]
mod swarm;

mod bounded_gathering;
mod consensus;
mod examples_run;
mod integrators;
mod leader_closed_loop;
mod metrics_modes;
mod model_analytic;
mod network;
mod paper_scenarios;
mod parallel;
mod sensors;
mod simulation_api;
mod slowest_mode;
mod swarm_files;
mod tune;
mod turbulence;
mod uniform_margin;
