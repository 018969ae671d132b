//! `./ipopt.opt` in the working directory must not override options set in
//! code. (Its own test binary: it changes the working directory.)

#![allow(clippy::unwrap_used)] // tests fail by panicking

use recede_ipopt::IpoptSolver;
use recede_nlp::examples::Hs071;
use recede_nlp::{Solver, Status};

#[test]
fn ipopt_opt_in_the_working_directory_is_ignored() {
    let dir = std::env::temp_dir().join(format!("recede-ipopt-opt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("ipopt.opt"), "max_iter 1\nprint_level 12\n").unwrap();
    std::env::set_current_dir(&dir).unwrap();
    let sol = IpoptSolver::default()
        .solve(&mut Hs071::new(), None)
        .unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(sol.status, Status::Solved, "ipopt.opt was read");
    assert!(sol.stats.iterations > 1);
}
