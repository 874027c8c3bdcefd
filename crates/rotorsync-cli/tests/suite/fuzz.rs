//! A seeded mutation fuzzer over the shipped scenario, tuning and study files
//! (`scenarios/examples`, `scenarios/paper`, `scenarios/bench`,
//! `scenarios/studies`): no input may panic, abort or hang the parsers,
//! `check`, `run`, `tune` or `sweep`.
//!
//! Each input is a shipped file with one to four mutations (a number
//! replaced by an extreme or non-finite value, a string by a hostile one,
//! lines deleted, duplicated or spliced in from another file, bytes
//! flipped). It goes through the library in this process — the scenario
//! and tuning parsers, then a few hundred steps of the simulation or one
//! candidate's evaluation — and, one input in [`SUBPROCESS_EVERY`], through
//! the binary: `check` and `run` (or `tune` for a tuning file) with tiny
//! `--limit` budgets and a time-out, which must end with exit code 0, 2 or
//! 3 and, on an error, a single line. A watchdog stops the process (with
//! the input written out) if one in-process input takes longer than
//! [`HANG_SECS`].
//!
//! Ignored by `cargo test`; run it with a time budget and a seed:
//!
//! ```sh
//! ROTORSYNC_FUZZ_SECS=60 ROTORSYNC_FUZZ_SEED=1 \
//!   cargo test --release -p rotorsync-cli --test suite fuzz:: -- --ignored --nocapture
//! ```
//!
//! (`ROTORSYNC_FUZZ_BIN` names another build of the binary to drive.)
//! Failing inputs are written to `target/fuzz-failures/` (the current one
//! to `target/fuzz-current.toml` before each in-process call); the same
//! seed replays the same sequence of inputs.

use rotorsync::rng::Stream;
use rotorsync::study::Study;
use rotorsync::tune::TuningProblem;
use rotorsync::{Limit, Limits, Scenario, Simulation};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// One input in this many also goes through the binary.
const SUBPROCESS_EVERY: u64 = 6;
/// Longest an in-process input may take [s] before it counts as a hang.
const HANG_SECS: u64 = 20;
/// Longest a command of the binary may take [s].
const COMMAND_SECS: u64 = 30;
/// Steps of the simulation run in process.
const IN_PROCESS_STEPS: usize = 300;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The budgets of the in-process calls and of the binary (`--limit`s).
fn tiny_limits() -> Vec<(Limit, u64)> {
    vec![
        (Limit::InputBytes, 2 << 20),
        (Limit::Agents, 2_000),
        (Limit::Edges, 200_000),
        (Limit::Steps, 20_000),
        (Limit::AgentSteps, 300_000),
        (Limit::TraceValues, 5_000_000),
        (Limit::Pairs, 20_000),
        (Limit::Population, 64),
        (Limit::Generations, 4),
        (Limit::Evaluations, 256),
        (Limit::TuneAgentSteps, 50_000_000),
    ]
}

/// A shipped file: its path, text, and whether it is a tuning or a study file.
struct Seed {
    path: PathBuf,
    text: String,
    tuning: bool,
    study: bool,
}

fn corpus() -> Vec<Seed> {
    let mut out = Vec::new();
    for dir in [
        "scenarios/examples",
        "scenarios/paper",
        "scenarios/bench",
        "scenarios/studies",
    ] {
        let mut files: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        for path in files {
            let text = std::fs::read_to_string(&path).unwrap();
            // Study files have a [design]; tuning files parameters without one.
            let study = text.contains("\n[design]");
            let tuning = !study && text.contains("[[parameters]]");
            out.push(Seed {
                path,
                text,
                tuning,
                study,
            });
        }
    }
    out
}

const NUMBERS: &[&str] = &[
    "0",
    "-0.0",
    "-1",
    "1",
    "2",
    "0.5",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e-308",
    "5e-324",
    "nan",
    "inf",
    "-inf",
    "18446744073709551615",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "1e15",
    "1e9",
    "100000",
    "65",
    "\"1/0\"",
    "\"t\"",
    "\"1/(t-0.5)\"",
    "\"ln(t-1)\"",
    "\"sqrt(-t)\"",
    "\"0/0*t\"",
    "\"t^1e308\"",
    "\"exp(t*1e6)\"",
    "\"if(t, 1/0, 0)\"",
    "[]",
    "{}",
    "true",
];

fn hostile_strings() -> Vec<String> {
    let mut v: Vec<String> = [
        "",
        "L",
        "F1",
        "F2",
        "a\\\"b",
        "x\\ny",
        "\\t",
        "é",
        "{i}",
        "F{i}{i}",
        "/dev/zero",
        "..",
        "nan",
        "leader",
        "follower",
        "solo",
        "rk4",
        "dopri5",
        "all",
        "edges",
        "ga",
        "cmaes",
        "de",
        "grid",
        "circle",
        "random",
        "line",
        "wedge",
        "nearest",
        "ring",
        "star",
        "chain",
        "complete",
        "random_in",
        "pulse",
        "step",
        "t",
        "1/(t-1)",
        "csv",
        "points",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.push("A".repeat(5000));
    v.push(format!("{}t{}", "(".repeat(99), ")".repeat(99)));
    v.push(format!("{}t{}", "sin(".repeat(300), ")".repeat(300)));
    v.push(std::iter::repeat_n("t", 2000).collect::<Vec<_>>().join("+"));
    v
}

/// Spans of number literals (not inside identifiers like `F1`).
fn number_spans(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = (b[i].is_ascii_digit() || b[i] == b'-' || b[i] == b'+')
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if starts {
            let mut j = i + 1;
            while j < b.len()
                && (b[j].is_ascii_digit()
                    || matches!(b[j], b'.' | b'e' | b'E' | b'_' | b'-' | b'+'))
            {
                j += 1;
            }
            if s[i..j].bytes().any(|c| c.is_ascii_digit()) {
                out.push((i, j));
            }
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Spans of the insides of double-quoted strings on one line.
fn string_spans(s: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (start, line) in line_starts(s) {
        let q: Vec<usize> = line.match_indices('"').map(|(k, _)| k).collect();
        for w in q.chunks(2) {
            if let [a, b] = w {
                out.push((start + a + 1, start + b));
            }
        }
    }
    out
}

fn line_starts(s: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut at = 0;
    for line in s.split_inclusive('\n') {
        out.push((at, line));
        at += line.len();
    }
    out
}

/// One random mutation of `text`.
fn mutate(text: &mut String, rng: &mut Stream, seeds: &[Seed], strings: &[String]) {
    let pick = |rng: &mut Stream, n: usize| rng.index(n.max(1));
    if text.is_empty() {
        text.push_str("[sim]\n");
    }
    match rng.index(10) {
        0..=2 => {
            let spans = number_spans(text);
            if !spans.is_empty() {
                let (a, b) = spans[pick(rng, spans.len())];
                let v = NUMBERS[pick(rng, NUMBERS.len())];
                text.replace_range(a..b, v);
            }
        }
        3 | 4 => {
            let spans = string_spans(text);
            if !spans.is_empty() {
                let (a, b) = spans[pick(rng, spans.len())];
                let v = &strings[pick(rng, strings.len())];
                text.replace_range(a..b, v);
            }
        }
        5 => {
            // Delete a line.
            let lines = line_starts(text);
            let (a, l) = lines[pick(rng, lines.len())];
            let len = l.len();
            text.replace_range(a..a + len, "");
        }
        6 => {
            // Duplicate a run of lines.
            let lines = line_starts(text);
            let k = pick(rng, lines.len());
            let n = 1 + pick(rng, 12);
            let end = lines.get(k + n).map_or(text.len(), |(a, _)| *a);
            let chunk = text[lines[k].0..end].to_string();
            text.insert_str(end, &chunk);
        }
        7 => {
            // Splice a line of another file in.
            let other = &seeds[pick(rng, seeds.len())].text;
            let olines = line_starts(other);
            let (_, l) = olines[pick(rng, olines.len())];
            let l = l.to_string();
            let lines = line_starts(text);
            let at = lines[pick(rng, lines.len())].0;
            text.insert_str(at, &l);
        }
        8 => {
            // Flip, insert or delete a byte (kept valid UTF-8).
            let mut bytes = std::mem::take(text).into_bytes();
            let at = pick(rng, bytes.len());
            match rng.index(3) {
                0 if !bytes.is_empty() => bytes[at] ^= 1 << rng.index(7),
                1 => {
                    let set = b"=[]{}\"',.#\n\\x0-+e";
                    bytes.insert(at, set[pick(rng, set.len())]);
                }
                _ if !bytes.is_empty() => {
                    bytes.remove(at);
                }
                _ => {}
            }
            *text = String::from_utf8_lossy(&bytes).into_owned();
        }
        _ => {
            // Scale a count-like integer up.
            let spans = number_spans(text);
            if !spans.is_empty() {
                let (a, b) = spans[pick(rng, spans.len())];
                let big = ["1000", "100000", "1000000", "1000000000", "999999"][pick(rng, 5)];
                text.replace_range(a..b, big);
            }
        }
    }
}

/// Runs `cmd` with a time-out; `None` if it had to be killed.
fn run_with_timeout(cmd: &mut Command) -> Option<std::process::Output> {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return Some(child.wait_with_output().unwrap());
        }
        if t0.elapsed() > Duration::from_secs(COMMAND_SECS) {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The library's paths on one input: parse, then a few steps or one
/// candidate; whether the input was accepted. Panics propagate (caught by
/// the caller).
fn in_process(text: &str, tuning: bool, dir: &Path, limits: &Limits) -> bool {
    let cap = limits.get(Limit::InputBytes);
    let read = |f: &str| -> Result<String, String> {
        let p = dir.join(f);
        match std::fs::metadata(&p) {
            Ok(m) if m.is_file() && m.len() <= cap => {
                std::fs::read_to_string(&p).map_err(|e| e.to_string())
            }
            Ok(_) => Err("not a small regular file".into()),
            Err(e) => Err(e.to_string()),
        }
    };
    if tuning {
        if let Ok(p) = TuningProblem::from_toml_str_limited(text, "fuzz", read, limits) {
            let _ = p.evaluate(&vec![0.5; p.dim()]);
            return true;
        }
        return false;
    }
    let mut read = read;
    if let Ok(sc) = Scenario::from_toml_str_limited(text, "fuzz", &mut read, limits)
        && let Ok(mut sim) = Simulation::new(sc)
    {
        for _ in 0..IN_PROCESS_STEPS {
            if !sim.step() {
                break;
            }
        }
        let _ = sim.metrics();
        return true;
    }
    false
}

/// A study file through the library: parse, then its first run.
fn in_process_study(text: &str, dir: &Path, limits: &Limits) -> bool {
    let cap = limits.get(Limit::InputBytes);
    let read = |f: &str| -> Result<String, String> {
        let p = dir.join(f);
        match std::fs::metadata(&p) {
            Ok(m) if m.is_file() && m.len() <= cap => {
                std::fs::read_to_string(&p).map_err(|e| e.to_string())
            }
            Ok(_) => Err("not a small regular file".into()),
            Err(e) => Err(e.to_string()),
        }
    };
    match Study::from_toml_str_limited(text, "fuzz", read, limits) {
        Ok(s) => {
            if s.runs() > 0 {
                let _ = s.run_point(0);
            }
            true
        }
        Err(_) => false,
    }
}

/// The binary on one input; `Err` says what went wrong.
fn through_binary(
    file: &Path,
    tuning: bool,
    study: bool,
    work: &Path,
    args: &[String],
) -> Result<(), String> {
    let bin = std::env::var("ROTORSYNC_FUZZ_BIN")
        .unwrap_or_else(|_| env!("CARGO_BIN_EXE_rotorsync").to_string());
    let out = work.join("out");
    let _ = std::fs::remove_dir_all(&out);
    let commands: Vec<Vec<String>> = if study {
        // One shard of at most a few runs: the parsers, the executor, the
        // outputs.
        vec![vec![
            "sweep".into(),
            file.display().to_string(),
            "--shard".into(),
            "0/16".into(),
            "--threads".into(),
            "1".into(),
            "--quiet".into(),
            "--out".into(),
            out.display().to_string(),
        ]]
    } else if tuning {
        vec![vec![
            "tune".into(),
            file.display().to_string(),
            "--population".into(),
            "4".into(),
            "--generations".into(),
            "1".into(),
            "--threads".into(),
            "1".into(),
            "--quiet".into(),
            "--out".into(),
            out.display().to_string(),
        ]]
    } else {
        vec![
            vec!["check".into(), file.display().to_string()],
            vec![
                "run".into(),
                file.display().to_string(),
                "--threads".into(),
                "1".into(),
                "--quiet".into(),
                "--out".into(),
                out.display().to_string(),
            ],
        ]
    };
    for c in commands {
        let Some(o) = run_with_timeout(Command::new(&bin).args(&c).args(args)) else {
            return Err(format!("`{}` did not end in {COMMAND_SECS} s", c[0]));
        };
        let stderr = String::from_utf8_lossy(&o.stderr);
        let code = o.status.code();
        if !matches!(code, Some(0 | 2 | 3)) {
            return Err(format!(
                "`{}` ended with {:?}: {}",
                c[0],
                o.status,
                stderr.chars().take(2000).collect::<String>()
            ));
        }
        if code != Some(0) && stderr.lines().count() != 1 {
            return Err(format!(
                "`{}`: the error is not one line: {}",
                c[0],
                stderr.chars().take(2000).collect::<String>()
            ));
        }
    }
    Ok(())
}

#[test]
#[ignore = "a fuzzing run: ROTORSYNC_FUZZ_SECS=N cargo test --release -p rotorsync-cli --test suite fuzz:: -- --ignored"]
fn fuzz_parsers_check_run_tune() {
    let secs: u64 = std::env::var("ROTORSYNC_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let seed: u64 = std::env::var("ROTORSYNC_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let seeds = corpus();
    let strings = hostile_strings();
    let mut limits = Limits::default();
    let mut args = Vec::new();
    for (l, v) in tiny_limits() {
        limits.set(l, v);
        args.push("--limit".to_string());
        args.push(format!("{l}={v}"));
    }
    let target = root().join("target");
    let current = target.join("fuzz-current.toml");
    let failures_dir = target.join("fuzz-failures");
    let work = tempfile::tempdir().unwrap();
    // Tuning files name their base scenario relative to themselves: the
    // paper's scenarios sit beside the fuzzed file.
    for s in &seeds {
        if s.path.parent().is_some_and(|p| p.ends_with("paper")) {
            std::fs::copy(&s.path, work.path().join(s.path.file_name().unwrap())).unwrap();
        }
    }
    let paper = root().join("scenarios/paper");

    // The watchdog: an in-process input running longer than HANG_SECS.
    let started = Arc::new(AtomicU64::new(0));
    let epoch = Instant::now();
    let hang_input = Arc::new(Mutex::new(String::new()));
    {
        let (started, hang_input, current) = (started.clone(), hang_input.clone(), current.clone());
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(Duration::from_millis(500));
                let s = started.load(Ordering::SeqCst);
                if s != 0 && epoch.elapsed().as_millis() as u64 > s + HANG_SECS * 1000 {
                    let text = hang_input.lock().map(|t| t.clone()).unwrap_or_default();
                    let _ = std::fs::write(&current, text);
                    eprintln!(
                        "fuzz: an in-process input ran longer than {HANG_SECS} s: {}",
                        current.display()
                    );
                    std::process::abort();
                }
            }
        });
    }

    let mut rng = Stream::new(seed, 0);
    let mut failures: Vec<String> = Vec::new();
    let (mut tried, mut via_binary, mut accepted) = (0u64, 0u64, 0u64);
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(secs) {
        let s = &seeds[rng.index(seeds.len())];
        let mut text = s.text.clone();
        for _ in 0..1 + rng.index(4) {
            mutate(&mut text, &mut rng, &seeds, &strings);
        }
        tried += 1;
        // Tuning files are read with the paper's folder as their base.
        let dir = if s.tuning {
            paper.clone()
        } else {
            s.path.parent().unwrap().to_path_buf()
        };
        if let Ok(mut h) = hang_input.lock() {
            h.clone_from(&text);
        }
        started.store(epoch.elapsed().as_millis() as u64 + 1, Ordering::SeqCst);
        let r = catch_unwind(AssertUnwindSafe(|| {
            if s.study {
                in_process_study(&text, &dir, &limits)
            } else {
                in_process(&text, s.tuning, &dir, &limits)
            }
        }));
        started.store(0, Ordering::SeqCst);
        accepted += u64::from(r.as_ref().is_ok_and(|ok| *ok));
        let mut failed = r.is_err().then(|| "panicked in process".to_string());
        if failed.is_none() && tried.is_multiple_of(SUBPROCESS_EVERY) {
            via_binary += 1;
            let file = work.path().join("fuzz.toml");
            std::fs::write(&file, &text).unwrap();
            failed = through_binary(&file, s.tuning, s.study, work.path(), &args).err();
        }
        if let Some(why) = failed {
            std::fs::create_dir_all(&failures_dir).unwrap();
            let name = failures_dir.join(format!("seed{seed}-input{tried}.toml"));
            std::fs::write(&name, &text).unwrap();
            eprintln!(
                "fuzz: input {tried} (from {}): {why} -> {}",
                s.path.display(),
                name.display()
            );
            failures.push(name.display().to_string());
        }
    }
    eprintln!(
        "fuzz: seed {seed}, {tried} inputs in {:.0} s ({accepted} accepted and run, {via_binary} also through the binary), {} failures",
        t0.elapsed().as_secs_f64(),
        failures.len()
    );
    assert!(failures.is_empty(), "failing inputs: {failures:?}");
}
