//! The saved Cassie OSC QP (`tests/fixtures/osc_qp_instance.json`) and a seeded, slowly varying
//! sequence of perturbations of it, shared by `tests/qp_osc.rs` and `benches/qp.rs`
//! (included with `#[path]`).

#![allow(dead_code)]

use std::path::Path;

use ctl::control::qp::DenseQp;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The instance and its stored Clarabel reference.
pub struct Instance {
    /// The QP (42 variables, 32 equalities, 30 inequalities).
    pub qp: DenseQp,
    /// Stored reference solution x (Clarabel, tol 1e-10).
    pub x_ref: DVector<f64>,
    /// Stored reference objective.
    pub objective_ref: f64,
    /// Inequality row ranges (of A_in): friction pyramid, input bounds.
    pub friction_rows: std::ops::Range<usize>,
    /// Torque-limit rows of A_in.
    pub input_rows: std::ops::Range<usize>,
}

fn matrix(v: &serde_json::Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).expect("matrix");
    let (m, n) = (rows.len(), rows.first().map_or(0, Vec::len));
    DMatrix::from_fn(m, n, |i, j| rows[i][j])
}

fn vector(v: &serde_json::Value) -> DVector<f64> {
    let x: Vec<f64> = serde_json::from_value(v.clone()).expect("vector");
    DVector::from_vec(x)
}

fn range(v: &serde_json::Value, n_eq: usize) -> std::ops::Range<usize> {
    let r: [usize; 2] = serde_json::from_value(v.clone()).expect("range");
    r[0] - n_eq..r[1] - n_eq
}

/// Load the saved instance.
pub fn load() -> Instance {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/osc_qp_instance.json");
    let text = std::fs::read_to_string(path).expect("fixture");
    let d: serde_json::Value = serde_json::from_str(&text).expect("json");
    let n_eq = d["n_eq"].as_u64().expect("n_eq") as usize;
    let qp = DenseQp::from_stacked(
        matrix(&d["P"]),
        vector(&d["q"]),
        &matrix(&d["A"]),
        &vector(&d["l"]),
        &vector(&d["u"]),
        n_eq,
    )
    .expect("instance shape");
    Instance {
        qp,
        x_ref: vector(&d["reference_solution"]["x"]),
        objective_ref: d["reference_solution"]["objective"]
            .as_f64()
            .expect("objective"),
        friction_rows: range(&d["row_blocks"]["friction_pyramid"], n_eq),
        input_rows: range(&d["row_blocks"]["input_bounds"], n_eq),
    }
}

/// `count` perturbations of the instance, as a 1 kHz stream would see them: every parameter
/// follows its own mean-reverting random walk θ ← clamp(0.95·θ + 0.15·U(−1, 1), −1, 1).
/// - q: qᵢ + 0.3·θ·(|qᵢ| + 0.5) (the λ entries act like a force-tracking term);
/// - P: every diagonal entry scaled by 1 + 0.2·θ (zeros stay zero);
/// - torque limits: ±u_max·10^(−1.75·(1 − θ) − 0.5), from 0.01 % to 32 % of the limit, so
///   they are often active;
/// - friction pyramid: the rows `±λ_t − μλ_z ≤ 0` get u = 2θ − 1.5 (tighter or looser), the
///   rows `λ_z ≥ 0` get l = 4 + 3θ (N).
pub fn perturbations(inst: &Instance, count: usize, seed: u64) -> Vec<DenseQp> {
    let base = &inst.qp;
    let (n, _, m_in) = base.shape();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut theta = vec![0.0f64; 2 * n + m_in];
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        for t in theta.iter_mut() {
            *t = (0.95 * *t + 0.15 * rng.random_range(-1.0..1.0)).clamp(-1.0, 1.0);
        }
        let mut qp = base.clone();
        for i in 0..n {
            let q0 = base.q()[i];
            qp.q_mut()[i] = q0 + 0.3 * theta[i] * (q0.abs() + 0.5);
            qp.P_mut()[(i, i)] = base.P()[(i, i)] * (1.0 + 0.2 * theta[n + i]);
        }
        for i in 0..m_in {
            let th = theta[2 * n + i];
            if inst.input_rows.contains(&i) {
                let b = base.u()[i] * 10f64.powf(-1.75 * (1.0 - th) - 0.5);
                qp.l_mut()[i] = -b;
                qp.u_mut()[i] = b;
            } else if inst.friction_rows.contains(&i) {
                if base.u()[i] == 0.0 {
                    qp.u_mut()[i] = 2.0 * th - 1.5;
                } else {
                    qp.l_mut()[i] = 4.0 + 3.0 * th;
                }
            }
        }
        out.push(qp);
    }
    out
}
