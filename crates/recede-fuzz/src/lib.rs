//! Fuzz targets: each takes arbitrary bytes and must return without a
//! panic — every bad input is a typed error. The same functions run under
//! cargo-fuzz (`fuzz/`, libFuzzer, `cargo xtask fuzz`), under proptest where
//! cargo-fuzz cannot run, and in `tests/corpus.rs`, which replays the kept
//! corpus and every crash ever found (`fuzz/regressions/<target>/`).
//!
//! ```
//! // Any bytes: the target returns (the outcome says what happened).
//! let outcome = recede_fuzz::scenario(b"model = \"car\"\nintervals = 0\n");
//! assert_eq!(outcome, recede_fuzz::Outcome::Rejected);
//! ```

use arbitrary::{Arbitrary, Unstructured};
use recede::models::design::{CarDesign, CarTerminalForm, Design, QuadraticDesign, UnicycleDesign};
use recede::models::{BrockettIntegrator, CarLike, KinematicBicycle, Unicycle};
use recede::mpc::Mpc;
use recede::nlp::examples::hock_schittkowski;
use recede::nlp::guard::Guarded;
use recede::nlp::{Nlp, NlpProblemData, Solver, WarmStart};
use recede::ocp::{Ocp, OcpNlp, Transcription};
use recede::scenario::Scenario;

/// What a target did with its input (for statistics; a crash is a panic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The input could not be decoded into a case.
    Undecodable,
    /// A typed error rejected it.
    Rejected,
    /// It ran to the end.
    Accepted,
}

/// The names of the targets, as `fuzz/fuzz_targets/<name>.rs`.
pub const TARGETS: [&str; 3] = ["scenario", "nlp_eval", "backends"];

/// Runs target `name` on `data` (`None` for an unknown name).
pub fn run(name: &str, data: &[u8]) -> Option<Outcome> {
    match name {
        "scenario" => Some(scenario(data)),
        "nlp_eval" => Some(nlp_eval(data)),
        "backends" => Some(backends(data)),
        _ => None,
    }
}

/// The scenario parser and checker: text → [`Scenario::from_toml`] →
/// [`Scenario::resolve`] → the loop's construction ([`Mpc::new`], for
/// horizons small enough to build quickly).
pub fn scenario(data: &[u8]) -> Outcome {
    let Ok(text) = std::str::from_utf8(data) else {
        return Outcome::Undecodable;
    };
    let Ok(sc) = Scenario::from_toml(text) else {
        return Outcome::Rejected;
    };
    let Ok(resolved) = sc.resolve() else {
        return Outcome::Rejected;
    };
    let Ok(solver) = recede::solver(&resolved.solver) else {
        // resolve() accepted a name the facade does not know.
        panic!("resolved solver `{}` is unknown", resolved.solver);
    };
    let small = sc.intervals.unwrap_or(20) <= 200;
    let built = match &resolved.system {
        recede::scenario::System::Unicycle(ocp) if small => {
            Mpc::new(ocp, solver, resolved.settings.clone()).map(|_| ())
        }
        recede::scenario::System::Car(ocp) if small => {
            Mpc::new(ocp, solver, resolved.settings.clone()).map(|_| ())
        }
        _ => Ok(()),
    };
    // A resolved scenario is valid: building its loop must not fail.
    if let Err(e) = built {
        panic!("a resolved scenario's loop failed to build: {e}");
    }
    Outcome::Accepted
}

/// A number as the fuzzer makes it: mostly of moderate size (where the
/// code does real work), sometimes NaN, an infinity, a huge or a tiny value
/// or any bit pattern.
#[derive(Debug, Clone, Copy)]
struct Num(f64);

impl<'a> Arbitrary<'a> for Num {
    fn arbitrary(u: &mut Unstructured<'a>) -> arbitrary::Result<Self> {
        let tag = u8::arbitrary(u)?;
        Ok(Num(match tag {
            0..=223 => f64::from(i16::arbitrary(u)?) / 4096.0,
            224 => f64::NAN,
            225 => f64::INFINITY,
            226 => f64::NEG_INFINITY,
            227 => 1e300,
            228 => -1e300,
            229 => f64::MIN_POSITIVE,
            230 => 0.0,
            231 => -0.0,
            _ => f64::from_bits(u64::arbitrary(u)?),
        }))
    }
}

fn nums(v: &[Num]) -> Vec<f64> {
    v.iter().map(|n| n.0).collect()
}

/// One OCP, chosen and parametrised by the fuzzer.
#[derive(Debug, Arbitrary)]
struct OcpCase {
    system: u8,
    transcription: u8,
    intervals: u8,
    branch: u8,
    t0: Num,
    /// The initial state; a wrong length now and then.
    x0: [Num; 3],
    x0_extra: Option<Vec<Num>>,
    z: Vec<Num>,
    lambda: Vec<Num>,
}

impl OcpCase {
    fn x0(&self) -> Vec<f64> {
        let mut x = nums(&self.x0);
        if let Some(extra) = &self.x0_extra {
            x.truncate(extra.len() % 3);
            x.extend(nums(extra));
        }
        x
    }
}

/// Which transcription a byte picks: single or multiple shooting, or
/// collocation of degree 1 to 4.
fn transcription(b: u8) -> Transcription {
    match b % 6 {
        0 => Transcription::SingleShooting,
        1 => Transcription::MultipleShooting,
        d => Transcription::Collocation {
            degree: usize::from(d - 1),
        },
    }
}

/// Calls `f` with the OCP the case names (every model and design the crate
/// ships: the unicycle's three designs, the car's two terminal forms, the
/// bicycle, Brockett's integrator).
fn with_ocp<R>(case: &OcpCase, f: &mut dyn FnMut(&mut dyn Nlp) -> R) -> Option<R> {
    let n = 1 + usize::from(case.intervals % 6);
    let t = transcription(case.transcription);
    fn go<D: Design, R>(
        design: D,
        n: usize,
        t: Transcription,
        case: &OcpCase,
        f: &mut dyn FnMut(&mut dyn Nlp) -> R,
    ) -> Option<R> {
        let ocp = Ocp::new(design, n).ok()?;
        let branch = usize::from(case.branch) % ocp.branch_count().max(1);
        let mut nlp = OcpNlp::new(&ocp, t, branch, case.t0.0, &case.x0()).ok()?;
        Some(f(&mut nlp))
    }
    match case.system % 7 {
        0 => go(UnicycleDesign::full_state(Unicycle::paper()), n, t, case, f),
        1 => go(UnicycleDesign::paper(Unicycle::paper()), n, t, case, f),
        2 => go(UnicycleDesign::quadratic(Unicycle::paper()), n, t, case, f),
        3 => go(CarDesign::new(CarLike::unit()), n, t, case, f),
        4 => go(
            CarDesign::new(CarLike::unit()).with_terminal_form(CarTerminalForm::Curvature),
            n,
            t,
            case,
            f,
        ),
        5 => {
            let model = KinematicBicycle::new(2.5, 2.0, 1.0, 0.6).ok()?;
            let design =
                QuadraticDesign::new(model, vec![1.0; 3], vec![0.1; 2], vec![10.0; 3], 2.0).ok()?;
            go(design, n, t, case, f)
        }
        _ => {
            let model = BrockettIntegrator::new(1.0).ok()?;
            let design =
                QuadraticDesign::new(model, vec![1.0; 3], vec![0.1; 2], vec![10.0; 3], 1.0).ok()?;
            go(design, n, t, case, f)
        }
    }
}

/// `v` cycled (or `fill` when empty) to length `n`.
fn cycled(v: &[f64], n: usize, fill: &[f64]) -> Vec<f64> {
    let src = if v.is_empty() { fill } else { v };
    (0..n)
        .map(|i| src.get(i % src.len().max(1)).copied().unwrap_or(0.0))
        .collect()
}

/// Every evaluation of a random OCP's NLP at a random point (objective,
/// gradient, constraints, Jacobian, Hessian), through the guards every
/// backend uses: a panic inside the NLP's code is a crash.
pub fn nlp_eval(data: &[u8]) -> Outcome {
    let Ok(case) = OcpCase::arbitrary(&mut Unstructured::new(data)) else {
        return Outcome::Undecodable;
    };
    let outcome = with_ocp(&case, &mut |nlp: &mut dyn Nlp| {
        let Ok(d) = NlpProblemData::read(nlp) else {
            panic!("an OCP's NLP has malformed data");
        };
        let z = cycled(&nums(&case.z), d.dims.n, &d.z0);
        let lambda = cycled(&nums(&case.lambda), d.dims.m, &[1.0]);
        let mut g = vec![0.0; d.dims.m];
        let mut grad = vec![0.0; d.dims.n];
        let mut jac = vec![0.0; d.dims.nnz_jacobian];
        let mut hess = vec![0.0; d.dims.nnz_hessian];
        let mut guarded = Guarded::new(nlp);
        let results = [
            guarded.objective(&z).map(|_| ()),
            guarded.gradient(&z, &mut grad).map(|_| ()),
            guarded.constraints(&z, &mut g).map(|_| ()),
            guarded.jacobian(&z, &mut jac).map(|_| ()),
            guarded.hessian(&z, &lambda, &mut hess).map(|_| ()),
        ];
        for r in results {
            if let Err(p) = r {
                panic!("an NLP callback panicked: {}", p.0);
            }
        }
        // Wrong buffer sizes are errors, not panics.
        let short = vec![0.0; d.dims.n.saturating_sub(1)];
        if let Err(p) = guarded.objective(&short) {
            panic!("a short point panicked: {}", p.0);
        }
    });
    match outcome {
        Some(()) => Outcome::Accepted,
        None => Outcome::Rejected,
    }
}

/// A backend, an iteration cap and a problem: a random OCP or a
/// Hock–Schittkowski problem from a random start.
#[derive(Debug, Arbitrary)]
struct BackendCase {
    backend: u8,
    iterations: u8,
    problem: u8,
    start: Vec<Num>,
    ocp: OcpCase,
}

fn backend(b: u8, iterations: usize) -> Box<dyn Solver> {
    let name = ["ipopt", "sqp", "argmin-lbfgs"][usize::from(b % 3)];
    let Ok(mut s) = recede::solver(name) else {
        panic!("the facade lost backend {name}");
    };
    s.settings_mut().max_iterations = iterations;
    s.settings_mut().time_limit = Some(std::time::Duration::from_millis(500));
    s
}

/// Solves with a capped iteration count and checks the solution's shape:
/// whatever the input, a backend returns a solution or a typed error.
fn solve_checked(solver: &mut dyn Solver, nlp: &mut dyn Nlp, start: &[f64]) -> Outcome {
    let Ok(d) = NlpProblemData::read(nlp) else {
        return Outcome::Rejected;
    };
    let warm = (!start.is_empty()).then(|| WarmStart {
        z: cycled(start, d.dims.n, &d.z0),
        lambda: None,
        bound_multipliers: None,
    });
    match solver.solve(nlp, warm.as_ref()) {
        Ok(sol) => {
            assert_eq!(
                sol.z.len(),
                d.dims.n,
                "{}: z has the wrong length",
                solver.name()
            );
            assert_eq!(
                sol.lambda.len(),
                d.dims.m,
                "{}: λ has the wrong length",
                solver.name()
            );
            if sol.status.is_success() {
                assert!(
                    sol.z.iter().all(|v| v.is_finite()) && sol.max_violation.is_finite(),
                    "{}: a success with a non-finite point or violation",
                    solver.name()
                );
            }
            Outcome::Accepted
        }
        Err(_) => Outcome::Rejected,
    }
}

/// Random problems through each backend at a few iterations.
pub fn backends(data: &[u8]) -> Outcome {
    let Ok(case) = BackendCase::arbitrary(&mut Unstructured::new(data)) else {
        return Outcome::Undecodable;
    };
    let mut solver = backend(case.backend, 1 + usize::from(case.iterations % 8));
    if case.problem % 2 == 0 {
        let mut problems = hock_schittkowski();
        let k = usize::from(case.problem / 2) % problems.len();
        return solve_checked(solver.as_mut(), &mut problems[k], &nums(&case.start));
    }
    let start = nums(&case.start);
    with_ocp(&case.ocp, &mut |nlp: &mut dyn Nlp| {
        solve_checked(solver.as_mut(), nlp, &start)
    })
    .unwrap_or(Outcome::Rejected)
}
