//! `recede run`: a short run writes complete JSON and CSV; an interrupted
//! one leaves valid records; the feedback map. Bad input: tests/suite/bad_inputs.rs.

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
    // Its bad grids: tests/suite/bad_inputs.rs.
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The `src` of every `<img>` in `html`.
fn image_sources(html: &str) -> Vec<String> {
    html.split("<img")
        .skip(1)
        .map(|tag| {
            let tag = &tag[..tag.find('>').unwrap()];
            let start = tag.find("src=\"").unwrap() + 5;
            let end = tag[start..].find('"').unwrap();
            tag[start..start + end].to_string()
        })
        .collect()
}

/// Headless Chromium: `RECEDE_CHROMIUM`, else Debian's. `None` when there
/// is none, which fails when `RECEDE_REQUIRE_CHROMIUM` is set (as `cargo
/// xtask test` sets it after installing Chromium).
fn chromium() -> Option<PathBuf> {
    let found = std::env::var_os("RECEDE_CHROMIUM")
        .map(PathBuf::from)
        .or_else(|| Some(PathBuf::from("/usr/bin/chromium")))
        .filter(|p| p.is_file());
    assert!(
        found.is_some() || std::env::var_os("RECEDE_REQUIRE_CHROMIUM").is_none(),
        "RECEDE_REQUIRE_CHROMIUM is set but no Chromium was found"
    );
    found
}

/// For each source, whether Chromium decodes it to an image of nonzero
/// size: a page of `<img>` whose `decode()` promises write one line each
/// into the DOM, dumped after the scripts ran.
fn decoded_in_chromium(
    chromium: &std::path::Path,
    sources: &[String],
    dir: &std::path::Path,
) -> Vec<bool> {
    let mut html = String::from(
        "<!doctype html><meta charset=utf-8><pre id=out></pre><script>\nconst srcs = [",
    );
    for s in sources {
        html.push_str(&format!("\"{s}\","));
    }
    html.push_str(
        "];\nPromise.all(srcs.map((s, k) => { const i = new Image(); i.src = s;\n\
         return i.decode().then(() => `ok ${i.naturalWidth} ${i.naturalHeight} ${k}`, () => `broken 0 0 ${k}`); }))\n\
         .then(r => { document.getElementById('out').textContent = 'done\\n' + r.join('\\n') + '\\n'; });\n</script>",
    );
    let page = dir.join("decode.html");
    std::fs::write(&page, html).unwrap();
    let out = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
        ])
        .args([
            "--disable-background-networking",
            "--disable-component-update",
        ])
        .args(["--virtual-time-budget=20000", "--dump-dom"])
        .arg(format!("--user-data-dir={}", dir.join("profile").display()))
        .arg(format!("file://{}", page.display()))
        .stderr(std::process::Stdio::null())
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&out.stdout);
    assert!(
        dom.contains("done"),
        "Chromium did not run the decode page ({})",
        out.status
    );
    let mut decoded = vec![false; sources.len()];
    for line in dom.lines() {
        if let [status, w, h, k] = line.split_whitespace().collect::<Vec<_>>()[..] {
            if let (Ok(k), Ok(w), Ok(h)) = (k.parse::<usize>(), w.parse::<u32>(), h.parse::<u32>())
            {
                decoded[k] = status == "ok" && w > 0 && h > 0;
            }
        }
    }
    decoded
}

#[test]
fn the_main_job_prints_a_summary_and_writes_a_report_whose_plots_decode() {
    use base64::Engine as _;
    let dir = temp("paper");
    let out = dir.join("report");
    let (ok, stdout, stderr) = recede(&[
        "paper",
        "--intervals",
        "10",
        "--duration",
        "0.3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    // Theorem 1: the paper's unicycle cost fails SC2, the designs run pass.
    assert!(stdout.contains("unicycle/paper"), "{stdout}");
    assert!(stdout.contains("SC2 VIOLATED"), "{stdout}");
    assert!(stdout.contains("unicycle/full-state (exact)                                SC1 ok, SC2 ok, SC3 ok, SC5a ok, SC5b ok"), "{stdout}");
    for title in [
        "Unicycle from (1, 1, 0)",
        "Car from (0, 0.5, π)",
        "Car from (0, 2, π)",
        "time to the 0.05 ball",
    ] {
        assert!(stdout.contains(title), "{title}: {stdout}");
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("<h2>Summary</h2>") && html.contains("Theorem 1"));
    let sources = image_sources(&html);
    assert_eq!(sources.len(), 15, "five plots for each of the three runs");
    for s in &sources {
        let data = s
            .strip_prefix("data:image/svg+xml;base64,")
            .expect("plots embedded as SVG data");
        let svg = base64::engine::general_purpose::STANDARD
            .decode(data)
            .unwrap();
        let svg = String::from_utf8(svg).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("<polyline"), "a plot without a line");
    }
    for run in ["unicycle", "car-right", "car-left"] {
        assert!(out.join(run).join("run.json").is_file(), "{run}");
    }
    match chromium() {
        Some(c) => {
            let decoded = decoded_in_chromium(&c, &sources, &dir);
            assert!(
                decoded.iter().all(|&d| d),
                "images Chromium did not decode: {decoded:?}"
            );
        }
        None => eprintln!("no Chromium: the report's images were checked as SVG text only"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `recede solve --json`: the library's solve of the same problem, printed
/// whole; the table form names the backend and the status; bad input is
/// a one-line error.
#[test]
fn solve_prints_the_plan_the_library_computes() {
    use recede::ocp::{Transcription, paper, solve_ocp};
    let (ok, stdout, stderr) = recede(&[
        "solve", "--model", "unicycle", "--x0", "1,1,0", "--solver", "sqp", "--json",
    ]);
    assert!(ok, "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let ocp = paper::unicycle(20).unwrap();
    let mut solver = recede::solver("sqp").unwrap();
    let sol = solve_ocp(
        &ocp,
        Transcription::MultipleShooting,
        0.0,
        &[1.0, 1.0, 0.0],
        solver.as_mut(),
    )
    .unwrap();
    assert_eq!(json["status"], format!("{:?}", sol.solution.status));
    assert_eq!(json["value"].as_f64().unwrap(), sol.solution.objective);
    assert_eq!(json["iterations"], sol.solution.stats.iterations);
    let states = json["states"].as_array().unwrap();
    assert_eq!(states.len(), 21);
    for (row, x) in states.iter().zip(&sol.trajectory.states) {
        let row: Vec<f64> = row
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(&row, x);
    }
    assert_eq!(json["controls"].as_array().unwrap().len(), 20);

    let (ok, stdout, stderr) = recede(&["solve", "--model", "car", "--x0", "0,2,3.14159"]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("ipopt through multiple-shooting: Solved"),
        "{stdout}"
    );
    assert_eq!(stdout.lines().count(), 2 + 1 + 21, "{stdout}");

    let (ok, _, stderr) = recede(&["solve", "--x0", "nan,1,0"]);
    assert!(!ok);
    assert!(stderr.contains("x0"), "{stderr}");
    let (ok, _, stderr) = recede(&["solve", "--t0", "inf"]);
    assert!(!ok);
    assert!(stderr.contains("--t0 inf"), "{stderr}");
}
