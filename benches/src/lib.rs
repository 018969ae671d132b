//! The bench harness: `cargo xtask bench` (the matrix in [`measure`], the
//! records in [`results`], tables and plots in [`render`]) and the shared
//! set-up of the criterion benchmarks (`cargo bench -p recede-benches`).

pub mod measure;
pub mod render;
pub mod results;
pub mod riccati_qp;

use recede_nlp::{Nlp, NlpProblemData};

/// The data and buffers for evaluating every derivative of an NLP once.
pub struct EvalBuffers {
    /// Static problem data.
    pub data: NlpProblemData,
    /// Gradient buffer.
    pub grad: Vec<f64>,
    /// Constraint buffer.
    pub g: Vec<f64>,
    /// Jacobian values.
    pub jac: Vec<f64>,
    /// Hessian values.
    pub hess: Vec<f64>,
    /// Multipliers used for the Hessian.
    pub lambda: Vec<f64>,
    /// The two points evaluations alternate between.
    points: [Vec<f64>; 2],
    /// The point of the next evaluation.
    next: usize,
}

impl EvalBuffers {
    /// Buffers sized for `nlp`.
    pub fn new(nlp: &dyn Nlp) -> Self {
        let data = NlpProblemData::read(nlp).expect("benchmark NLPs are valid");
        let d = data.dims;
        Self {
            grad: vec![0.0; d.n],
            g: vec![0.0; d.m],
            jac: vec![0.0; d.nnz_jacobian],
            hess: vec![0.0; d.nnz_hessian],
            lambda: vec![0.1; d.m],
            points: [data.z0.clone(), data.z0.iter().map(|v| v + 1e-6).collect()],
            next: 0,
            data,
        }
    }

    /// One evaluation of f, ∇f, g and J — what a first-order method needs
    /// at each new iterate — alternating points as
    /// [`EvalBuffers::evaluate_all`] does; returns f.
    pub fn evaluate_first_order(&mut self, nlp: &mut dyn Nlp) -> f64 {
        let k = self.advance();
        self.first_order_at(nlp, k).unwrap_or(f64::NAN)
    }

    /// One evaluation of f, ∇f, g, J and the Lagrangian Hessian — what a
    /// second-order method needs at each new iterate — at the initial point
    /// and, on the next call, at a point next to it: an NLP that keeps what
    /// it evaluated at the last point does not answer from it; returns f.
    pub fn evaluate_all(&mut self, nlp: &mut dyn Nlp) -> f64 {
        let k = self.advance();
        let f = self.first_order_at(nlp, k);
        let hessian = nlp.hessian_values(&self.points[k], 1.0, &self.lambda, &mut self.hess);
        match (f, hessian) {
            (Some(f), Ok(())) => f,
            _ => f64::NAN,
        }
    }

    /// The point of this evaluation; the next one uses the other.
    fn advance(&mut self) -> usize {
        let k = self.next;
        self.next = 1 - k;
        k
    }

    /// f, ∇f, g and J at point `k`; f if all succeeded.
    fn first_order_at(&mut self, nlp: &mut dyn Nlp, k: usize) -> Option<f64> {
        let z = &self.points[k];
        let f = nlp.objective(z).ok()?;
        nlp.gradient(z, &mut self.grad).ok()?;
        nlp.constraints(z, &mut self.g).ok()?;
        nlp.jacobian_values(z, &mut self.jac).ok()?;
        Some(f)
    }
}
