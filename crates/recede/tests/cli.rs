//! `recede run`: a short run writes complete JSON and CSV; bad input gives a
//! one-line error naming the offending value and a non-zero exit code.

#![allow(clippy::unwrap_used)] // tests fail by panicking
#![cfg(feature = "ipopt")]

use std::path::PathBuf;
use std::process::Command;

fn recede(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_recede"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("recede-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_short_run_writes_json_and_csv() {
    let dir = temp("run");
    let out = dir.join("out");
    let (ok, stdout, stderr) = recede(&[
        "run",
        "--x0",
        "-1,0.5,1.5708",
        "--duration",
        "0.5",
        "--budget",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("5 steps"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(json["run"]["steps"].as_array().unwrap().len(), 5);
    assert_eq!(json["scenario"]["x0"][0], -1.0);
    let csv = std::fs::read_to_string(out.join("run.csv")).unwrap();
    assert_eq!(csv.lines().count(), 6);
    assert!(csv.starts_with("t,x0,x1,x2,u0,u1,source"));
    for plot in ["trajectory", "states", "controls", "value", "solve_times"] {
        let svg = std::fs::read_to_string(out.join(format!("{plot}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<polyline"),
            "{plot}.svg"
        );
    }
    // A scenario file, with a flag overriding one of its fields.
    let sc = dir.join("s.toml");
    std::fs::write(
        &sc,
        "model = \"car\"\nx0 = [0.0, 2.0, 3.14159]\nduration = 0.2\nbudget = 0.0\nintervals = 10\n",
    )
    .unwrap();
    let (ok, stdout, stderr) = recede(&[
        "run",
        "--scenario",
        sc.to_str().unwrap(),
        "--duration",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("car") && stdout.contains("1 steps"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_one_line_and_a_failure() {
    let dir = temp("bad");
    let bad_toml = dir.join("bad.toml");
    std::fs::write(&bad_toml, "model = \"car\"\nx0 = [0.0, 2.0\n").unwrap();
    let typo = dir.join("typo.toml");
    std::fs::write(&typo, "modle = \"car\"\n").unwrap();
    let out = dir.join("o");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["run", "--model", "bus"], "unknown model `bus`"),
        (vec!["run", "--design", "fancy"], "unknown design `fancy`"),
        (vec!["run", "--solver", "snopt"], "unknown solver `snopt`"),
        (
            vec!["run", "--transcription", "direct"],
            "unknown transcription `direct`",
        ),
        (vec!["run", "--x0", "1,nan,0"], "x0[1] = NaN"),
        (
            vec!["run", "--x0", "1,1"],
            "initial state: expected length 3, got 2",
        ),
        (vec!["run", "--delta", "5"], "delta = 5"),
        (vec!["run", "--intervals", "0"], "intervals"),
        (
            vec!["run", "--scenario", bad_toml.to_str().unwrap()],
            "scenario",
        ),
        (vec!["run", "--scenario", typo.to_str().unwrap()], "modle"),
        (
            vec!["run", "--scenario", "/nonexistent/s.toml"],
            "cannot read scenario",
        ),
        (
            vec![
                "run",
                "--duration",
                "0.1",
                "--budget",
                "0",
                "--out",
                "/proc/recede-forbidden",
            ],
            "cannot create output directory",
        ),
    ];
    for (mut args, expected) in cases {
        if !args.contains(&"--out") {
            args.extend(["--out", out.to_str().unwrap()]);
        }
        let (ok, _, stderr) = recede(&args);
        assert!(!ok, "{args:?} succeeded");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn feedback_map_writes_json_and_svg_and_rejects_bad_grids() {
    let dir = temp("map");
    let out = dir.join("m");
    let (ok, stdout, stderr) = recede(&[
        "feedback-map",
        "--model",
        "unicycle",
        "--theta",
        "0.5",
        "--x-min",
        "-1",
        "--x-max",
        "1",
        "--y-min",
        "0.5",
        "--y-max",
        "1",
        "--n",
        "2",
        "--intervals",
        "10",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("4 states"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("feedback_map.json")).unwrap())
            .unwrap();
    assert_eq!(json.as_array().unwrap().len(), 4);
    assert!(
        std::fs::read_to_string(out.join("feedback_map.svg"))
            .unwrap()
            .contains("<circle")
    );
    for (args, expected) in [
        (vec!["feedback-map", "--n", "0"], "n = 0"),
        (
            vec!["feedback-map", "--x-min", "2", "--x-max", "1"],
            "empty grid",
        ),
        (vec!["feedback-map", "--model", "bus"], "unknown model"),
        (vec!["feedback-map", "--theta", "nan"], "theta = NaN"),
    ] {
        let (ok, _, stderr) = recede(&args);
        assert!(
            !ok && stderr.trim().lines().count() == 1 && stderr.contains(expected),
            "{args:?}: {stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
