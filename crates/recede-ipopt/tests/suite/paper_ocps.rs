//! The paper's unicycle and car OCPs solve through all three
//! transcriptions from a set of initial states, and the transcriptions agree
//! on the optimal value.
//!
//! Tolerance of the agreement: single and multiple shooting discretise
//! identically (RK4 with the cost as an extra state), so from the same
//! guess they must reach the same value to the solver tolerance (1e-6
//! relative). Radau collocation (degree 3) integrates the same continuous
//! problem with a different scheme; with N = 20 the two discretisations of
//! a fixed control sequence differ by about 1e-5 relative
//! (`recede-ocp/tests/suite/transcriptions.rs`), and optimal values by the same
//! order: we require 1e-3 relative, and print the figures.
//!
//! The default guess follows the auxiliary strategy where it is defined (the
//! unicycle everywhere): from a standstill guess, collocation from (0, 1, 0)
//! stalls at Ipopt's iteration limit with the dual infeasibility at 5e-3,
//! and from (−1, 0.5, π/2) all three transcriptions end in a local minimum of
//! value 9.51 instead of 2.25.

#![allow(clippy::unwrap_used)] // tests fail by panicking

use std::f64::consts::{FRAC_PI_2, PI};

use recede_ipopt::IpoptSolver;
use recede_models::design::{CarBranch, Design, TerminalSet};
use recede_models::scalar::wrap;
use recede_nlp::{Solver, Status, WarmStart};
use recede_ocp::{OcpNlp, Transcription, paper, solve_ocp};

#[test]
fn unicycle_ocp_through_every_transcription() {
    let ocp = paper::unicycle(20).unwrap();
    let mut solver = IpoptSolver::default();
    for x0 in [
        [1.0, 1.0, 0.0],
        [-1.0, 0.5, FRAC_PI_2],
        [0.0, 1.0, 0.0],
        [2.0, -1.0, PI],
        [0.5, 0.0, PI],
    ] {
        let mut values = Vec::new();
        for t in Transcription::ALL {
            let mut nlp = OcpNlp::new(&ocp, t, 0, 0.0, &x0).unwrap();
            let sol = solver.solve(&mut nlp, None).unwrap();
            assert_eq!(sol.status, Status::Solved, "{} from {x0:?}", t.name());
            assert!(
                sol.max_violation < 1e-6,
                "{} from {x0:?}: {}",
                t.name(),
                sol.max_violation
            );
            let end = nlp.trajectory(&sol.z).unwrap().states[20].clone();
            assert!(
                ocp.design().terminal_set().distance(&end) < 1e-5,
                "{} ends at {end:?}",
                t.name()
            );
            values.push(sol.objective);
        }
        let (ss, ms, col) = (values[0], values[1], values[2]);
        println!("unicycle from {x0:?}: SS {ss:.8} MS {ms:.8} collocation {col:.8}");
        assert!((ss - ms).abs() <= 1e-6 * ms, "{ss} vs {ms}");
        assert!((col - ms).abs() <= 1e-3 * ms, "{col} vs {ms}");
    }
}

/// From these starts every transcription finds a feasible plan from the
/// default guess (the car's auxiliary strategy exists only on S, so the
/// guess is a straight drive at half speed). From (−1, −1, 0.5), (0, 0.5, π)
/// and (1, 1, 0) Ipopt reports local infeasibility or the iteration limit on
/// every branch for at least one transcription: the car needs better
/// guesses (a family of turn-left / turn-right manoeuvres, the closed loop's
/// shifted plan) and a terminal set whose S2 equality does not degenerate at
/// the origin — a tracked defect, written up in the docs.
#[test]
fn car_ocp_through_every_transcription() {
    let ocp = paper::car(20).unwrap();
    let mut solver = IpoptSolver::default();
    for x0 in [[0.0, 2.0, PI], [2.0, 3.0, PI]] {
        let mut found = Vec::new();
        for t in Transcription::ALL {
            let s = solve_ocp(&ocp, t, 0.0, &x0, &mut solver).unwrap();
            let end = s.trajectory.states.last().unwrap().clone();
            let set = ocp.design().terminal_set();
            // The NLP's criterion: the branch constraints within the terminal
            // tolerance. (Near the origin the S2 heading equality scales like
            // ρ², so the Euclidean distance to S can be larger there.)
            let viol = set.constraint_violation(s.branch, &end);
            assert!(
                viol <= ocp.terminal_tolerance() + 1e-9,
                "{} from {x0:?}: ends at {end:?}, violation {viol:e}",
                t.name()
            );
            found.push((s.branch, s.solution.objective));
        }
        println!("car from {x0:?}: {found:?}");
        let (ss, ms, col) = (found[0].1, found[1].1, found[2].1);
        assert_eq!(found[0].0, found[1].0);
        assert!((ss - ms).abs() <= 1e-6 * ms, "{ss} vs {ms}");
        assert!((col - ms).abs() <= 1e-3 * ms, "{col} vs {ms}");
    }
    // (0, 2, π) = (0, 2 Rmin, π): the optimum is the auxiliary arc itself,
    // W = (6π + π³) / 3, turning left.
    let s = solve_ocp(
        &ocp,
        Transcription::MultipleShooting,
        0.0,
        &[0.0, 2.0, PI],
        &mut solver,
    )
    .unwrap();
    assert!(
        (s.solution.objective - (6.0 * PI + PI.powi(3)) / 3.0).abs() < 1e-3,
        "{}",
        s.solution.objective
    );
    assert!(
        s.trajectory.controls[0][1] > 0.0,
        "first curvature {:?}",
        s.trajectory.controls[0]
    );
}

/// The paper's five-branch form accepts a wrong heading at the origin: the
/// S2 heading equality `(x² − y²) sin θ − 2xy cos θ = 0` scales like ρ², so
/// within the terminal tolerance (1e-6) a plan ending within ~1e-3 of the
/// origin satisfies it with any heading. From (0, 0.5, π) Ipopt's S2-upper
/// plan (value 36.41) ends there heading 1.3 rad off: not in S. The
/// curvature form, warm-started with the same controls, moves the end onto
/// the lower unit arc (value 46.30) and its end state is in S.
#[test]
fn paper_form_s2_accepts_a_wrong_heading_at_the_origin_and_the_curvature_form_does_not() {
    let x0 = [0.0, 0.5, PI];
    let t = Transcription::MultipleShooting;
    let paper_ocp = paper::car(20).unwrap();
    let mut solver = IpoptSolver::default();
    let s2_upper = CarBranch::S2Upper.index();
    let mut nlp = OcpNlp::new(&paper_ocp, t, s2_upper, 0.0, &x0).unwrap();
    let z = nlp.constant_guess(&[1.0, 1.0]).unwrap();
    let warm = |z: Vec<f64>| WarmStart {
        z,
        lambda: None,
        bound_multipliers: None,
    };
    let sol = solver.solve(&mut nlp, Some(&warm(z))).unwrap();
    let end = nlp.trajectory(&sol.z).unwrap().states.pop().unwrap();
    let set = paper_ocp.design().terminal_set();
    println!("paper form: {:?} {} end {end:?}", sol.status, sol.objective);
    assert!(sol.max_violation <= 1e-6, "{}", sol.max_violation);
    assert!(set.constraint_violation(s2_upper, &end) <= 1e-6);
    assert!(end[0].hypot(end[1]) < 1e-3, "{end:?}");
    assert!(wrap(end[2]).abs() > 0.5, "{end:?}");
    assert!(set.distance(&end) > 0.5, "{}", set.distance(&end));

    let controls = nlp.trajectory(&sol.z).unwrap().controls.concat();
    let curv = paper::car_curvature(20).unwrap();
    let mut cn = OcpNlp::new(&curv, t, 0, 0.0, &x0).unwrap();
    let z = cn.encode_controls(&controls).unwrap();
    let sol = solver.solve(&mut cn, Some(&warm(z))).unwrap();
    let end = cn.trajectory(&sol.z).unwrap().states.pop().unwrap();
    println!(
        "curvature form: {:?} {} end {end:?}",
        sol.status, sol.objective
    );
    assert!(sol.status.is_success(), "{:?}", sol.status);
    assert!(
        curv.design().terminal_set().distance(&end) < 1e-5,
        "{end:?}"
    );
    assert!(set.distance(&end) < 1e-5, "{end:?}");
    assert!(sol.objective > 40.0, "{}", sol.objective);
    // It turns right first (the paper's case y < Rmin).
    assert!(sol.z[1] < -0.5, "first curvature {}", sol.z[1]);
}
