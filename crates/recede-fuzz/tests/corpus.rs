//! The fuzz targets on every input kept in `fuzz/corpus/<target>/` and on
//! every crash ever found (`fuzz/regressions/<target>/`, each file named
//! after what it found): none may panic. The ignored tests are the proptest
//! fallback `cargo xtask fuzz` runs where cargo-fuzz cannot (no nightly
//! toolchain); `RECEDE_FUZZ_CASES` sets how many inputs each gets.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::path::{Path, PathBuf};

use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use recede_fuzz::{Outcome, TARGETS, run};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.is_file());
    v.sort();
    v
}

#[test]
fn the_kept_corpus_and_every_regression_replay_without_a_panic() {
    for target in TARGETS {
        let mut corpus = files(&fuzz_dir().join("corpus").join(target));
        corpus.extend(files(&fuzz_dir().join("seeds").join(target)));
        assert!(!corpus.is_empty(), "fuzz/corpus/{target} is empty");
        let regressions = files(&fuzz_dir().join("regressions").join(target));
        let (mut accepted, mut rejected) = (0, 0);
        for path in corpus.iter().chain(&regressions) {
            let data = std::fs::read(path).unwrap();
            match run(target, &data) {
                Some(Outcome::Accepted) => accepted += 1,
                Some(_) => rejected += 1,
                None => panic!("unknown target {target}"),
            }
        }
        println!(
            "{target}: {} corpus + {} regression inputs, {accepted} accepted, {rejected} rejected",
            corpus.len(),
            regressions.len()
        );
    }
}

/// The scenario seeds (`fuzz/seeds/scenario`, which the corpus
/// minimisation leaves alone) are valid files: the fuzzer mutates from
/// accepted scenarios.
#[test]
fn the_scenario_seeds_are_valid() {
    let seeds = files(&fuzz_dir().join("seeds/scenario"));
    assert!(seeds.len() >= 5, "{seeds:?}");
    for path in seeds {
        let data = std::fs::read(&path).unwrap();
        assert_eq!(
            recede_fuzz::scenario(&data),
            Outcome::Accepted,
            "{}",
            path.display()
        );
    }
}

fn cases() -> u32 {
    std::env::var("RECEDE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64)
}

/// Scenario text from fields, values and junk (numbers at the edges of
/// their types, NaN, infinities, strings, arrays, tables).
fn scenario_text() -> impl Strategy<Value = String> {
    let key = prop_oneof![
        Just("model"),
        Just("design"),
        Just("smoothing"),
        Just("x0"),
        Just("transcription"),
        Just("solver"),
        Just("intervals"),
        Just("delta"),
        Just("duration"),
        Just("stop_radius"),
        Just("budget"),
        Just("warm_up"),
        Just("iterations_per_step"),
        Just("bogus"),
    ];
    let number = prop_oneof![
        any::<f64>().prop_map(|v| format!("{v:?}")),
        any::<i64>().prop_map(|v| v.to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("1e308".to_string()),
        Just("18446744073709551616".to_string()),
    ];
    let word = prop_oneof![
        Just("car"),
        Just("unicycle"),
        Just("paper"),
        Just("curvature"),
        Just("full-state"),
        Just("quadratic"),
        Just("ipopt"),
        Just("sqp"),
        Just("argmin-lbfgs"),
        Just("collocation-radau3"),
        Just("single-shooting"),
        Just(""),
        Just("é\u{0}"),
    ]
    .prop_map(|w| format!("{w:?}"));
    let value = prop_oneof![
        number.clone(),
        word,
        prop::collection::vec(number, 0..5).prop_map(|v| format!("[{}]", v.join(", "))),
        Just("true".to_string()),
        Just("{ a = 1 }".to_string()),
        "[ -~]{0,12}",
    ];
    prop::collection::vec((key, value), 0..8).prop_map(|lines| {
        lines
            .into_iter()
            .map(|(k, v)| format!("{k} = {v}\n"))
            .collect::<String>()
    })
}

/// Counts of each outcome per target, printed by the fallback's tests.
static COUNTS: [[AtomicUsize; 3]; 3] = [const { [const { AtomicUsize::new(0) }; 3] }; 3];

fn count(target: usize, o: Outcome) {
    let k = match o {
        Outcome::Undecodable => 0,
        Outcome::Rejected => 1,
        Outcome::Accepted => 2,
    };
    COUNTS[target][k].fetch_add(1, Ordering::Relaxed);
}

fn print_counts(target: usize) {
    let c: Vec<usize> = COUNTS[target]
        .iter()
        .map(|a| a.load(Ordering::Relaxed))
        .collect();
    println!(
        "proptest {}: {} executions ({} undecodable, {} rejected, {} accepted), 0 crashes",
        TARGETS[target],
        c.iter().sum::<usize>(),
        c[0],
        c[1],
        c[2]
    );
}

#[test]
#[ignore = "fuzzing: cargo xtask fuzz runs it where cargo-fuzz cannot"]
fn fuzz_with_proptest_then_report() {
    fuzz_scenario_with_proptest();
    fuzz_nlp_eval_with_proptest();
    fuzz_backends_with_proptest();
    (0..3).for_each(print_counts);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    fn fuzz_scenario_with_proptest(text in scenario_text()) {
        count(0, recede_fuzz::scenario(text.as_bytes()));
    }

    fn fuzz_nlp_eval_with_proptest(data in prop::collection::vec(any::<u8>(), 0..600)) {
        count(1, recede_fuzz::nlp_eval(&data));
    }

    fn fuzz_backends_with_proptest(data in prop::collection::vec(any::<u8>(), 0..600)) {
        count(2, recede_fuzz::backends(&data));
    }
}
