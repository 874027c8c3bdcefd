//! Command-line definition (clap derive), kept apart from the work.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Consensus formation flight of 6-DoF quadrotor swarms: simulate, check,
/// reproduce the paper, tune gains.
#[derive(Debug, Parser)]
#[command(name = "rotorsync", version, about, long_about = None)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
    /// Raise (or lower) a budget checked before any work, NAME=VALUE,
    /// repeatable: input_bytes, agents, edges, steps, agent_steps,
    /// trace_values, pairs, population, generations, evaluations,
    /// tune_agent_steps (defaults and meaning: docs/scenario.md, "Limits";
    /// a study's runs count as evaluations: docs/studies.md).
    #[arg(long = "limit", value_name = "NAME=VALUE", global = true)]
    pub limits: Vec<String>,
}

/// Commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario and write DIR/trace.csv and DIR/summary.json (and
    /// DIR/plots/ with --plots).
    Run {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Do not record a trace (metrics and summary only).
        #[arg(long)]
        no_trace: bool,
        /// Trace only these agents (comma-separated ids, in this order).
        #[arg(long, value_delimiter = ',')]
        trace_agents: Option<Vec<String>>,
        /// Trace only these per-agent columns (comma-separated, e.g. x,y,altitude).
        #[arg(long, value_delimiter = ',')]
        trace_columns: Option<Vec<String>>,
        /// Keep one trace row in N (the scenario's record_every; the final row is always kept).
        #[arg(long, default_value_t = 1)]
        trace_every: usize,
        /// Trace file format (parquet: for large teams and long runs).
        #[arg(long, value_enum, default_value_t = TraceFormat::Csv)]
        trace_format: TraceFormat,
        /// Threads stepping the agents (default: all cores). Results are
        /// bit-identical on any number; teams under 64 agents run on one.
        #[arg(long)]
        threads: Option<usize>,
        /// Seed of the run's random streams (network, sensors, turbulence),
        /// instead of the file's `[sim] seed`.
        #[arg(long)]
        seed: Option<u64>,
        /// No progress bar and no closing line (errors are still printed).
        #[arg(long)]
        quiet: bool,
        /// Also write figures under DIR/plots/: top view, 3-D snapshot,
        /// spread per channel, histogram of final formation errors.
        #[arg(long)]
        plots: bool,
        /// Instants of the top view [s], comma-separated (default: start,
        /// middle, end).
        #[arg(long, value_delimiter = ',', requires = "plots")]
        plot_times: Option<Vec<f64>>,
        /// Draw the communication graph's edges in the scatter figures.
        #[arg(long, requires = "plots")]
        plot_edges: bool,
    },
    /// Validate a scenario and print what would run, the graph analysis and
    /// the linear prediction of the consensus modes. Above 60 agents, a
    /// summary: counts, in-degree range, reachability, the slowest mode and
    /// a bound on the fastest, computed without dense matrices.
    Check {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Print everything whatever the size: every agent and edge, the
        /// dense Laplacian, every eigenvalue and its predicted modes.
        /// Refused beyond 5000 agents.
        #[arg(long)]
        full: bool,
    },
    /// Rerun every experiment of the paper's Section 4 and write plots and a report.
    Reproduce {
        /// Output folder.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Run only the experiment with this name (see `--list`).
        #[arg(long)]
        only: Option<String>,
        /// List the experiments and exit.
        #[arg(long)]
        list: bool,
        /// Skip the tuning comparison (GA and CMA-ES runs).
        #[arg(long)]
        no_tune: bool,
    },
    /// Tune parameters of a scenario with an optimizer (GA, CMA-ES, DE).
    Tune(TuneArgs),
    /// Write an interactive 3-D replay of a run as one self-contained HTML
    /// page (works offline): DIR/replay.html for a `run` folder, one
    /// EXPERIMENT/replay.html per experiment of a `reproduce` folder.
    View {
        /// Output folder of `rotorsync run` (with a trace) or `rotorsync reproduce`.
        dir: PathBuf,
        /// The page (a `run` folder) or the folder of the pages (a
        /// `reproduce` folder, one EXPERIMENT.html each).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Frames embedded at most (trace rows kept by a uniform stride;
        /// default: what keeps the page's data under 12 MB, at most 2000).
        #[arg(long)]
        max_frames: Option<usize>,
    },
    /// Run a study (parameter grid, Monte Carlo, Latin hypercube, Sobol):
    /// DIR/runs.csv, runs.parquet, summary.json, plots/, report.html.
    Sweep(SweepArgs),
    /// Combine the shards of a study (`sweep --shard I/N`) into the output
    /// of the unsharded run.
    Merge(MergeArgs),
}

/// Arguments of `rotorsync sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Study file (TOML, see docs/studies.md).
    pub file: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "study")]
    pub out: PathBuf,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Resume the study whose checkpoint is in this folder (its outputs go there).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Run only shard I of N (0 <= I < N): the runs whose index is I mod N.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// Arguments of `rotorsync merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shards' output folders (every shard of one study, once each).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// The file format of `run`'s trace.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TraceFormat {
    /// `trace.csv`: a header, then one line per time, one column per agent
    /// and quantity.
    Csv,
    /// `trace.parquet`: Apache Parquet, one row per time and agent.
    Parquet,
}

/// Arguments of `rotorsync tune`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// Tuning file (TOML).
    pub file: PathBuf,
    /// Random seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Optimizer: ga, cmaes or de (overrides the file).
    #[arg(long)]
    pub optimizer: Option<String>,
    /// Population size (overrides the file).
    #[arg(long)]
    pub population: Option<usize>,
    /// Number of generations (overrides the file).
    #[arg(long)]
    pub generations: Option<usize>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "tuned")]
    pub out: PathBuf,
    /// Resume from the checkpoint in this folder.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}
