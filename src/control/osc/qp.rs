//! Assembly of the OSC quadratic program, Diss. (3.18)-(3.25).
//!
//! Decision variables `x = [v̇ (nv), u (nu), λ_c (contact forces, 3 or 2 per active point),
//! λ_h (one per holonomic constraint), ε (no-slip slack, optional)]`. Cost (3.18):
//! `Σ_i ‖ÿ_cmd,i - J_i v̇ - J̇_i v‖²_{W_i} + ‖u‖²_{W_u} + ‖v̇‖²_{W_acc} + ‖λ - λ_des‖²_{W_λ}
//! + w_soft ‖ε‖²`, written as `½ xᵀ P x + qᵀ x` (all terms halved alike). Equalities: dynamics
//! (3.19) `M v̇ + C = B u + J_cᵀ λ_c + J_hᵀ λ_h`, holonomic (3.20) `J_h v̇ + J̇_h v = 0`, no-slip
//! (3.21) `J_c v̇ + J̇_c v = ε` (ε ≡ 0 unless soft). Inequalities: friction pyramid
//! (3.22)-(3.24) in world axes (`|λ_t| ≤ μ λ_n`, `λ_n ≥ 0`) and input bounds (3.25).

use nalgebra::{DMatrix, DVector};

/// A dense QP `min ½ xᵀ P x + qᵀ x` s.t. `A_eq x = b_eq`, `l ≤ A_in x ≤ u`.
#[derive(Debug, Clone, Default)]
pub struct QpData {
    /// Hessian (n × n).
    pub p: DMatrix<f64>,
    /// Linear term (n).
    pub q: DVector<f64>,
    /// Equality matrix (m_eq × n).
    pub a_eq: DMatrix<f64>,
    /// Equality right-hand side.
    pub b_eq: DVector<f64>,
    /// Inequality matrix (m_in × n).
    pub a_in: DMatrix<f64>,
    /// Inequality lower bounds (`-inf` allowed).
    pub l_in: DVector<f64>,
    /// Inequality upper bounds (`+inf` allowed).
    pub u_in: DVector<f64>,
}

impl QpData {
    /// Resizes (zeroing) to `n` variables, `m_eq` equalities and `m_in` inequalities.
    pub fn resize(&mut self, n: usize, m_eq: usize, m_in: usize) {
        if self.p.nrows() != n || self.a_eq.nrows() != m_eq || self.a_in.nrows() != m_in {
            self.p = DMatrix::zeros(n, n);
            self.q = DVector::zeros(n);
            self.a_eq = DMatrix::zeros(m_eq, n);
            self.b_eq = DVector::zeros(m_eq);
            self.a_in = DMatrix::zeros(m_in, n);
            self.l_in = DVector::zeros(m_in);
            self.u_in = DVector::zeros(m_in);
        } else {
            // On the contiguous storage: a memset, several times faster than the
            // element-wise `Matrix::fill` (13 % of a Cassie tick in `perf` before).
            self.p.as_mut_slice().fill(0.0);
            self.q.as_mut_slice().fill(0.0);
            self.a_eq.as_mut_slice().fill(0.0);
            self.b_eq.as_mut_slice().fill(0.0);
            self.a_in.as_mut_slice().fill(0.0);
            self.l_in.as_mut_slice().fill(0.0);
            self.u_in.as_mut_slice().fill(0.0);
        }
    }

    /// Objective value at `x`.
    pub fn objective(&self, x: &DVector<f64>) -> f64 {
        0.5 * x.dot(&(&self.p * x)) + self.q.dot(x)
    }

    /// Largest violation of the constraints at `x`.
    pub fn violation(&self, x: &DVector<f64>) -> f64 {
        let eq = (&self.a_eq * x - &self.b_eq).amax();
        let ax = &self.a_in * x;
        let mut worst = eq;
        for i in 0..ax.len() {
            worst = worst.max(self.l_in[i] - ax[i]).max(ax[i] - self.u_in[i]);
        }
        worst.max(0.0)
    }
}

/// Solves OSC QPs: the dense warm-started active-set solver ([`crate::control::qp`]), with
/// clarabel ([`super::clarabel`]) as the fallback when it does not report `Solved`.
#[derive(Debug)]
pub struct OscQpSolver {
    dense: crate::control::qp::DenseQp,
    solver: crate::control::qp::QpSolver,
    /// Solves that needed the clarabel fallback.
    pub fallbacks: u64,
}

impl OscQpSolver {
    /// A solver with default settings (warm start on).
    pub fn new() -> Result<Self, crate::control::qp::QpError> {
        Ok(Self {
            dense: crate::control::qp::DenseQp::new(0, 0, 0),
            solver: crate::control::qp::QpSolver::new(crate::control::qp::QpSettings::default())?,
            fallbacks: 0,
        })
    }

    /// Solves `qp`: the primal solution, or the reason no solver could. `qp` is lent to the
    /// dense solver without a copy and is unchanged on return.
    pub fn solve(&mut self, qp: &mut QpData) -> Result<DVector<f64>, String> {
        let (n, m_eq, m_in) = (qp.p.nrows(), qp.a_eq.nrows(), qp.a_in.nrows());
        if self.dense.shape() != (n, m_eq, m_in) {
            // The dense problem keeps the shape of the buffers it holds between solves, so
            // the warm start is cleared only when the QP's shape changes.
            self.dense.resize(n, m_eq, m_in);
            self.solver.clear_warm_start();
        }
        self.lend(qp);
        let status = self.solver.solve(&self.dense).status;
        self.lend(qp);
        if status == crate::control::qp::QpStatus::Solved {
            return Ok(self.solver.solution().x.clone());
        }
        self.fallbacks += 1;
        super::clarabel::solve(qp)
    }

    /// Swaps `qp`'s buffers with the dense problem's (twice: back to where they were).
    fn lend(&mut self, qp: &mut QpData) {
        self.dense.swap_storage(
            &mut qp.p,
            &mut qp.q,
            &mut qp.a_eq,
            &mut qp.b_eq,
            &mut qp.a_in,
            &mut qp.l_in,
            &mut qp.u_in,
        );
    }
}
