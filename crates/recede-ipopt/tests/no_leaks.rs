//! Every way a solve can end frees its Ipopt problem: after each path of
//! `examples/every_path.rs` no problem is alive. Alone in its test binary,
//! so no other solve runs while the count is read. (`cargo xtask
//! reliability` runs the same paths under valgrind's leak checker.)

#![allow(clippy::unwrap_used)] // tests fail by panicking

#[path = "../examples/every_path.rs"]
mod every_path;

#[test]
fn every_path_frees_its_ipopt_problem() {
    let paths = every_path::run_every_path();
    assert_eq!(paths.len(), 11);
    for (path, ended, live) in &paths {
        assert_eq!(*live, 0, "{path}: {ended}");
    }
    let ended = |p: &str| {
        paths
            .iter()
            .find(|x| x.0 == p)
            .map(|x| x.1.clone())
            .unwrap()
    };
    assert_eq!(ended("solved"), "Solved");
    assert_eq!(ended("infeasible"), "Infeasible");
    assert_eq!(ended("NaN from a callback"), "EvaluationError");
    assert!(
        ended("panicking callback").contains("blew up"),
        "{}",
        ended("panicking callback")
    );
    assert!(ended("unknown option").contains("no_such_option"));
    assert_eq!(ended("time limit"), "TimeLimit");
    assert_eq!(
        ended("kept across two solves"),
        "Ok(Solved) Ok(Solved), 1 alive while kept"
    );
    assert_eq!(
        ended("kept for several NLPs"),
        "Ok(Infeasible), 2 alive with two NLPs, 4 after five more, all solved: true"
    );
    assert!(
        ended("inverted bounds").contains("bounds"),
        "{}",
        ended("inverted bounds")
    );
}
