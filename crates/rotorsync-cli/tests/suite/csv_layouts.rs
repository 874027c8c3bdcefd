//! `[[groups]]` layouts from CSV files: `layout = "csv"` reads the rows
//! `x,y,altitude` of a file next to the scenario, for initial positions and
//! formation offsets, and runs exactly as the same points written inline;
//! bad files get the one-line error naming the field, the file and the line.

use assert_cmd::Command;
use std::path::Path;

fn rotorsync() -> Command {
    let mut c = Command::cargo_bin("rotorsync").expect("binary built");
    c.env("RUST_BACKTRACE", "1");
    c
}

const STARTS: [[f64; 3]; 4] = [
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.2],
    [-1.0, 1.0, 0.9],
    [1.5, 1.0, 1.1],
];
const SLOTS: [[f64; 3]; 4] = [
    [-2.0, 0.0, 0.0],
    [-4.0, 0.0, 0.0],
    [-2.0, 2.0, 0.0],
    [-4.0, 2.0, 0.0],
];

fn scenario(initial: &str, formation: &str) -> String {
    format!(
        r#"name = "csv_layout"
[sim]
dt = 0.001
t_final = 1.0
[[agents]]
id = "L"
initial = {{ altitude = 1.0 }}
controller = {{ kind = "leader", references = {{ altitude = "1.0" }} }}
[[groups]]
count = 4
id = "F{{i}}"
controller = {{ kind = "follower", gains = {{ gravity_feedforward = true }} }}
initial = {initial}
formation = {formation}
[graph]
generate = {{ kind = "chain" }}
"#
    )
}

fn csv(rows: &[[f64; 3]]) -> String {
    let mut s = String::from("x,y,altitude\n");
    for r in rows {
        s += &format!("{},{},{}\n", r[0], r[1], r[2]);
    }
    s
}

fn inline(rows: &[[f64; 3]]) -> String {
    let pts: Vec<String> = rows
        .iter()
        .map(|r| format!("[{}, {}, {}]", r[0], r[1], r[2]))
        .collect();
    format!("{{ layout = \"points\", points = [{}] }}", pts.join(", "))
}

fn run(dir: &Path, file: &str, out: &str) -> std::process::Output {
    rotorsync()
        .arg("run")
        .arg(dir.join(file))
        .arg("--out")
        .arg(dir.join(out))
        .output()
        .unwrap()
}

#[test]
fn csv_rows_run_as_the_same_points_inline() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir(d.path().join("data")).unwrap();
    std::fs::write(d.path().join("data/starts.csv"), csv(&STARTS)).unwrap();
    // Spaces and a comment line are allowed.
    let slots = csv(&SLOTS)
        .replace(',', ", ")
        .replacen('\n', "\n# slots behind the leader\n", 1);
    std::fs::write(d.path().join("data/slots.csv"), slots).unwrap();
    let from_csv = scenario(
        r#"{ layout = "csv", file = "data/starts.csv" }"#,
        r#"{ layout = "csv", file = "data/slots.csv" }"#,
    );
    std::fs::write(d.path().join("csv.toml"), from_csv).unwrap();
    std::fs::write(
        d.path().join("inline.toml"),
        scenario(&inline(&STARTS), &inline(&SLOTS)),
    )
    .unwrap();
    for (f, o) in [("csv.toml", "a"), ("inline.toml", "b")] {
        let r = run(d.path(), f, o);
        assert!(
            r.status.success(),
            "{f}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
    let a = std::fs::read(d.path().join("a/trace.csv")).unwrap();
    let b = std::fs::read(d.path().join("b/trace.csv")).unwrap();
    assert!(
        a == b,
        "the CSV layout's trace differs from the inline points'"
    );
    // The rows really are the starts: F4's initial x in the first trace row.
    let text = String::from_utf8(a).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "F4.x").unwrap();
    assert_eq!(row[col].parse::<f64>().unwrap(), 1.5);
    // check reads the files too.
    let c = rotorsync()
        .arg("check")
        .arg(d.path().join("csv.toml"))
        .output()
        .unwrap();
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
}

#[test]
fn bad_csv_files_get_one_line_naming_field_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    let cases: [(&str, Option<&str>, &[&str]); 5] = [
        (
            "missing",
            None,
            &["groups[0].initial.file", "missing.csv", "cannot read"],
        ),
        (
            "columns",
            Some("x,y\n1,2\n"),
            &[
                "groups[0].initial.file",
                "columns.csv",
                "header must be `x,y,altitude`",
            ],
        ),
        (
            "short",
            Some("x,y,altitude\n1,2,3\n4,5\n"),
            &["short.csv", "line 3", "2 values, expected 3"],
        ),
        (
            "nan",
            Some("x,y,altitude\n1,2,3\n1,inf,3\n"),
            &["nan.csv", "line 3", "`inf` is not a finite number"],
        ),
        (
            "count",
            Some("x,y,altitude\n1,2,3\n"),
            &["groups[0].initial", "4"],
        ),
    ];
    for (name, text, needles) in cases {
        let file = format!("{name}.csv");
        if let Some(t) = text {
            std::fs::write(d.path().join(&file), t).unwrap();
        }
        let sc = scenario(
            &format!("{{ layout = \"csv\", file = \"{file}\" }}"),
            &inline(&SLOTS),
        );
        let path = d.path().join(format!("{name}.toml"));
        std::fs::write(&path, sc).unwrap();
        let r = rotorsync().arg("check").arg(&path).output().unwrap();
        assert_eq!(r.status.code(), Some(2), "{name}");
        let err = String::from_utf8(r.stderr).unwrap();
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(&path.display().to_string()),
            "{name}: {err}"
        );
        for n in needles {
            assert!(err.contains(n), "{name}: `{n}` missing in {err}");
        }
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}
