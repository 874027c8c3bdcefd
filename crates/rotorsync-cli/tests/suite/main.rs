//! Every integration test of this crate in one binary: one link and one
//! codegen of the shared dependencies instead of one per file (the
//! suite's build time). `cargo test --release --test suite NAME::` runs
//! one file's tests.

#[path = "../common/mod.rs"]
mod common;
#[path = "../../../rotorsync/tests/common/swarm.rs"]
mod swarm;

mod check_margins;
mod check_scale;
mod cli_env_errors;
mod cli_errors;
mod cli_run;
mod csv_layouts;
mod fuzz;
mod hostile;
mod network_cli;
mod run_plots;
mod run_threads;
mod sweep_cli;
mod trace_parquet;
mod tune_cli;
mod view_browser;
mod view_cli;
