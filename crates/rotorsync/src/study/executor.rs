//! Running a study's runs: shards, the parallel executor, checkpoints.
//!
//! * **Shards.** `Shard { index: I, count: N }` holds the runs `i` with
//!   `i mod N = I` (round robin: neighbouring runs — a grid's neighbouring
//!   points, whose cost is alike — go to different shards, so the shards of
//!   a study whose cost grows along an axis get about the same work). The
//!   shards `0/N … (N−1)/N` partition the runs.
//! * **Order.** A session runs the shard's runs from its `done`-th on, in
//!   batches: each batch evaluated in parallel (rayon `par_iter`, results
//!   collected in order), then its rows handed to
//!   [`SweepObserver::on_row`] in run order and a [`SweepCheckpoint`] to
//!   [`SweepObserver::on_checkpoint`]. [`Study::run_point`] being pure, the
//!   rows are the same whatever the number of threads or where a session
//!   was interrupted.
//! * **Memory.** A batch's rows are held until they are handed over; the
//!   executor keeps nothing else (the caller keeps what it wants).

use super::{Row, Study};
use crate::tune::{ExecError, ObserverError};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Version of the checkpoint layout.
pub const SWEEP_CHECKPOINT_FORMAT: u64 = 1;

/// A deterministic slice of a study's runs: those `i` with `i mod count = index`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I, from 0.
    pub index: usize,
    /// N ≥ 1.
    pub count: usize,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { index: 0, count: 1 }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// Parses `I/N` (`0 ≤ I < N`).
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "`{}` is not I/N with 0 ≤ I < N (e.g. 0/4)",
                crate::limits::excerpt(s, 40)
            )
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 {
            return Err(format!("`{s}`: N must be at least 1"));
        }
        if index >= count {
            return Err(format!(
                "shard {index}/{count} does not exist: I must be less than N (shards 0/{count} to {}/{count})",
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Runs of the shard in a study of `runs` runs.
    pub fn len(&self, runs: usize) -> usize {
        if self.index >= runs {
            0
        } else {
            (runs - self.index).div_ceil(self.count)
        }
    }

    /// Whether the shard has no run.
    pub fn is_empty(&self, runs: usize) -> bool {
        self.len(runs) == 0
    }

    /// The run index of the shard's `k`-th run.
    pub fn run(&self, k: usize) -> usize {
        self.index + k * self.count
    }
}

/// Where a session of a shard stands, taken after each batch.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SweepCheckpoint {
    /// Layout version, [`SWEEP_CHECKPOINT_FORMAT`].
    pub format: u64,
    /// The study's identity ([`Study::fingerprint`]).
    pub fingerprint: String,
    /// The study's seed.
    pub seed: u64,
    /// The shard.
    pub shard: Shard,
    /// Runs of the shard.
    pub runs: usize,
    /// Runs done (the shard's first `done`, handed over as rows).
    pub done: usize,
}

impl SweepCheckpoint {
    /// Whether every run of the shard is done.
    pub fn complete(&self) -> bool {
        self.done >= self.runs
    }
}

/// Receives a session's progress; every method has a default that does nothing.
pub trait SweepObserver {
    /// Once, before the first batch: runs of the shard, runs already done.
    fn on_start(&mut self, _runs: usize, _done: usize) {}
    /// After each run, from the worker thread that did it (any order).
    fn on_run(&self) {}
    /// Each row, in run order.
    ///
    /// # Errors
    /// Whatever storing it failed with; the session stops.
    fn on_row(&mut self, _row: &Row) -> Result<(), ObserverError> {
        Ok(())
    }
    /// After each batch's rows.
    ///
    /// # Errors
    /// Whatever storing it failed with; the session stops.
    fn on_checkpoint(&mut self, _c: &SweepCheckpoint) -> Result<(), ObserverError> {
        Ok(())
    }
}

impl SweepObserver for () {}

/// The result of one session.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepOutcome {
    /// Runs of the shard done after the session.
    pub done: usize,
    /// Runs of the shard.
    pub runs: usize,
    /// Runs of this session.
    pub session_runs: usize,
    /// Wall time of this session [s].
    pub wall_time_s: f64,
    /// Threads of the pool.
    pub threads: usize,
}

impl SweepOutcome {
    /// Every run of the shard is done.
    pub fn complete(&self) -> bool {
        self.done >= self.runs
    }
}

/// Runs a shard's runs in parallel batches; see the module documentation.
#[derive(Clone, Debug, Default)]
pub struct SweepExecutor {
    threads: Option<usize>,
    batch: Option<usize>,
    stop_after: Option<usize>,
    stop: Option<Arc<AtomicBool>>,
}

impl SweepExecutor {
    /// An executor on the global rayon pool.
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs on a pool of its own with `n` threads (`0` is refused by `run`).
    pub fn threads(mut self, n: usize) -> Self {
        self.threads = Some(n);
        self
    }

    /// Runs per batch (between checkpoints); default 32 per thread.
    pub fn batch(mut self, n: usize) -> Self {
        self.batch = Some(n.max(1));
        self
    }

    /// Ends the session after the first checkpoint at which at least `runs`
    /// runs of the shard are done (as if killed right after it).
    pub fn stop_after(mut self, runs: Option<usize>) -> Self {
        self.stop_after = runs;
        self
    }

    /// Ends the session before the next batch once `flag` is set.
    pub fn stop_flag(mut self, flag: Arc<AtomicBool>) -> Self {
        self.stop = Some(flag);
        self
    }

    /// Runs `shard` of `study` from its `done`-th run on, reporting to `observer`.
    ///
    /// # Errors
    /// [`ExecError::NoThreads`] / [`ExecError::ThreadPool`] if the pool
    /// cannot be started, [`ExecError::Observer`] if the observer fails (the
    /// rows handed over before stay valid).
    pub fn run<O>(
        &self,
        study: &Study,
        shard: Shard,
        done: usize,
        observer: &mut O,
    ) -> Result<SweepOutcome, ExecError>
    where
        O: SweepObserver + Sync + ?Sized,
    {
        let runs = shard.len(study.runs());
        self.run_list(study, shard, runs, &|k| shard.run(k), done, observer)
    }

    /// Runs the runs `indices` (each `< study.runs()`) of `study` from the
    /// `done`-th on, handing their rows to `observer` in the order of
    /// `indices`; checkpoints count positions in `indices` (their `shard`
    /// is `0/1`). For front ends that choose the runs themselves.
    ///
    /// # Errors
    /// As [`SweepExecutor::run`].
    pub fn run_indices<O>(
        &self,
        study: &Study,
        indices: &[usize],
        done: usize,
        observer: &mut O,
    ) -> Result<SweepOutcome, ExecError>
    where
        O: SweepObserver + Sync + ?Sized,
    {
        self.run_list(
            study,
            Shard::default(),
            indices.len(),
            &|k| indices[k],
            done,
            observer,
        )
    }

    fn run_list<O>(
        &self,
        study: &Study,
        shard: Shard,
        runs: usize,
        index: &(dyn Fn(usize) -> usize + Sync),
        done: usize,
        observer: &mut O,
    ) -> Result<SweepOutcome, ExecError>
    where
        O: SweepObserver + Sync + ?Sized,
    {
        let (pool, threads) = crate::tune::executor::thread_pool(self.threads)?;
        let batch = self.batch.unwrap_or(32 * threads).max(1);
        let mut done = done.min(runs);
        let start = done;
        observer.on_start(runs, done);
        let t0 = Instant::now();
        while done < runs {
            if self
                .stop
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
            {
                break;
            }
            let end = (done + batch).min(runs);
            let obs: &O = observer;
            let work = || {
                (done..end)
                    .into_par_iter()
                    .map(|k| {
                        let row = study.run_point(index(k));
                        obs.on_run();
                        row
                    })
                    .collect::<Vec<Row>>()
            };
            let rows = match &pool {
                Some(p) => p.install(work),
                None => work(),
            };
            for row in &rows {
                observer.on_row(row).map_err(ExecError::Observer)?;
            }
            done = end;
            let c = SweepCheckpoint {
                format: SWEEP_CHECKPOINT_FORMAT,
                fingerprint: study.fingerprint().to_string(),
                seed: study.info().seed,
                shard,
                runs,
                done,
            };
            observer.on_checkpoint(&c).map_err(ExecError::Observer)?;
            if self.stop_after.is_some_and(|n| done >= n) && done < runs {
                break;
            }
        }
        Ok(SweepOutcome {
            done,
            runs,
            session_runs: done - start,
            wall_time_s: t0.elapsed().as_secs_f64(),
            threads,
        })
    }
}
