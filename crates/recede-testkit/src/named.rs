//! Test problems by name, for the backends' `trace` examples:
//! `hs071`, a Hock–Schittkowski name (`hs010`, …), or
//! `unicycle-{ss,ms,col}` / `car-{ss,ms,col}` (the paper's OCPs, N = 20,
//! initial state from `X0="x,y,θ"`, default `1,1,0`, terminal branch from
//! `BRANCH=k`, default 0).

use recede_nlp::Nlp;
use recede_nlp::examples::{Hs071, hock_schittkowski, more_hock_schittkowski};
use recede_ocp::{OcpNlp, Transcription, paper};

/// Runs `f` on the problem called `name`.
pub fn with_named_problem<R>(
    name: &str,
    f: impl FnOnce(&mut dyn Nlp) -> R,
) -> Result<R, Box<dyn std::error::Error>> {
    let x0: Vec<f64> = std::env::var("X0")
        .unwrap_or_else(|_| "1,1,0".to_string())
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let branch: usize = std::env::var("BRANCH").map_or(Ok(0), |b| b.parse())?;
    let transcription = match name.rsplit('-').next() {
        Some("ss") => Some(Transcription::SingleShooting),
        Some("ms") => Some(Transcription::MultipleShooting),
        Some("col") => Some(Transcription::COLLOCATION),
        _ => None,
    };
    Ok(match transcription {
        Some(t) if name.starts_with("car") => {
            let car = paper::car(20)?;
            f(&mut OcpNlp::new(&car, t, branch, 0.0, &x0)?)
        }
        Some(t) => {
            let unicycle = paper::unicycle(20)?;
            f(&mut OcpNlp::new(&unicycle, t, branch, 0.0, &x0)?)
        }
        None if name == "hs071" => f(&mut Hs071::new()),
        None => {
            let mut p = hock_schittkowski()
                .into_iter()
                .chain(more_hock_schittkowski())
                .find(|p| p.name == name)
                .ok_or_else(|| format!("unknown problem {name}"))?;
            f(&mut p)
        }
    })
}
