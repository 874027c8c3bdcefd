//! Bad `[wind]`, `[sensors]` and drag parameters (issue 11): `check` and
//! `run` exit with code 2 and one line naming the file, the field and the
//! reason, never a panic; `run` writes nothing. And `run --seed` changes
//! the gusts and the sensor noise of a run.

use assert_cmd::Command;

fn rotorsync() -> Command {
    let mut c = Command::cargo_bin("rotorsync").expect("binary built");
    c.env("RUST_BACKTRACE", "1");
    c
}

const BASE: &str = "[sim]\ndt = 0.001\nt_final = 0.05\n[[agents]]\nid = \"L\"\n\
                    controller = { kind = \"leader\" }\n";

#[test]
fn bad_wind_sensors_and_drag_exit_2_with_one_line() {
    let cases = [
        (
            "[vehicle]\ndrag_linear = -0.1\n",
            "field `vehicle.drag_linear`: must be >= 0, got -0.1",
        ),
        (
            "[wind]\nw20 = -5.0\n",
            "field `wind.w20`: must be >= 0 (0: no turbulence), got -5",
        ),
        (
            "[wind]\nmodel = \"karman\"\n",
            "field `wind.model`: unknown variant `karman`, expected `dryden`",
        ),
        (
            "[sensors]\nposition = { sigma = -1.0 }\n",
            "field `sensors.position.sigma`: must be >= 0, got -1",
        ),
        (
            "[sensors]\nrates = { period = 0.0025 }\n",
            "field `sensors.rates.period`: must be a whole multiple of dt = 0.001, got 0.0025",
        ),
        (
            "[sensors]\nvelocity = \"rtk\"\n",
            "field `sensors.velocity`: unknown variant `rtk`, expected one of `gps`, `imu`, `exact`",
        ),
        (
            "[sensors]\nvelocity = \"imu\"\n",
            "field `sensors.velocity`: the imu preset measures attitude and rates, not velocity",
        ),
    ];
    let tmp = tempfile::tempdir().unwrap();
    for (k, (extra, want)) in cases.iter().enumerate() {
        let path = tmp.path().join(format!("bad{k}.toml"));
        std::fs::write(&path, format!("{BASE}{extra}")).unwrap();
        let out_dir = tmp.path().join(format!("out{k}"));
        for cmd in ["check", "run"] {
            let mut c = rotorsync();
            c.arg(cmd).arg(&path);
            if cmd == "run" {
                c.arg("--out").arg(&out_dir);
            }
            let o = c.output().unwrap();
            let stderr = String::from_utf8(o.stderr).unwrap();
            assert_eq!(o.status.code(), Some(2), "{cmd} {extra}: {stderr}");
            assert_eq!(stderr.lines().count(), 1, "{cmd}: {stderr}");
            let line = stderr.trim_end();
            assert_eq!(line, format!("error: {}: {want}", path.display()), "{cmd}");
        }
        assert!(!out_dir.join("summary.json").exists());
    }
}

#[test]
fn the_seed_flag_changes_gusts_and_noise() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("gusty.toml");
    std::fs::write(
        &path,
        format!(
            "{BASE}[vehicle]\ndrag_linear = 0.3\n[wind]\nmean = [3.0, 0.0, 0.0]\nw20 = 10.0\n\
             [sensors]\nattitude = \"imu\"\n"
        ),
    )
    .unwrap();
    let trace = |seed: &str, dir: &str| {
        let out = tmp.path().join(dir);
        let mut c = rotorsync();
        c.arg("run")
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .arg("--quiet");
        if !seed.is_empty() {
            c.arg("--seed").arg(seed);
        }
        c.assert().success();
        std::fs::read_to_string(out.join("trace.csv")).unwrap()
    };
    let a = trace("", "a");
    assert_eq!(a, trace("0", "b"), "the default seed is 0");
    assert_ne!(a, trace("1", "c"));
}
