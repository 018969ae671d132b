//! `recede run`: a short run writes complete JSON and CSV; an interrupted
//! one leaves valid records; the feedback map. Bad input: tests/bad_inputs.rs.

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
    assert_eq!(json["status"], "complete");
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

/// An interrupted run leaves a valid run.json behind: the file is rewritten
/// atomically (temporary file + rename) every half second while the loop
/// runs, so every read of it parses, and after a SIGKILL it holds the steps
/// recorded up to its last checkpoint, marked `running`.
#[test]
fn an_interrupted_run_leaves_valid_records() {
    let dir = temp("kill");
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_recede"))
        .args(["run", "--duration", "100", "--budget", "0", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let json = out.join("run.json");
    let start = std::time::Instant::now();
    let (mut reads, mut last_steps) = (0, 0);
    while last_steps < 20 {
        assert!(
            start.elapsed().as_secs() < 300,
            "no checkpoint with 20 steps"
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        if let Ok(text) = std::fs::read_to_string(&json) {
            let v: serde_json::Value = serde_json::from_str(&text)
                .unwrap_or_else(|e| panic!("read {reads}: {e}: {text:.200}"));
            assert_eq!(v["status"], "running");
            let steps = v["run"]["steps"].as_array().unwrap().len();
            assert!(steps >= last_steps, "{steps} < {last_steps}");
            last_steps = steps;
            reads += 1;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["status"], "running");
    let steps = v["run"]["steps"].as_array().unwrap();
    assert!(steps.len() >= 20);
    for (k, s) in steps.iter().enumerate() {
        assert_eq!(s["step"], k);
    }
    println!(
        "{reads} reads while running, {} steps recorded",
        steps.len()
    );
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
    // Its bad grids: tests/bad_inputs.rs.
    std::fs::remove_dir_all(&dir).unwrap();
}
