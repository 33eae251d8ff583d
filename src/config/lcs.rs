//! LCS task files (`model = "lcs"`): a linear complementarity system given directly as
//! matrices, with the C3 MPC that controls it and the initial state (issue #6: "a task may
//! also give an LCS directly as matrices in TOML"). The plant of such a task is the LCS itself,
//! stepped with Lemke (c3.md §1.1); `tasks/cartpole_softwalls.toml` is the cartpole with soft
//! walls of c3.md §5.
//!
//! Schema ([`LcsTaskConfig`]): `name`, `model = "lcs"`, `steps`; `[lcs]` dt and the matrices
//! A, B, D, d, E, F, H, c (row-major arrays of rows; vectors as arrays) of
//! x⁺ = A x + B u + D λ + d, 0 ≤ λ ⊥ E x + F λ + H u + c ≥ 0 (Diss. eq. 5.6–5.9);
//! `[cost]` horizon N, Q, R (a vector = diagonal, or a matrix), QN (the same, or `"dare"`),
//! x_des; `[c3]` the ADMM options and the diagonal weights G and U over z = [x; λ; u]
//! (G_eta, U_eta over η for the C3+ projection); `[initial]` x; optional `[success]` (a box
//! the state must stay in for `hold_steps` consecutive steps).
//!
//! Every dimension is checked against n = rows of A, m = columns of D, k = columns of B, and a
//! wrong one is reported at the offending key as `file:line:col`, naming the expected shape.

use super::check::Checker;
use super::document::{kp, Document, KeyPath};
use super::error::ConfigError;
use super::robot::absolute;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A dense matrix as rows.
pub type Rows = Vec<Vec<f64>>;

/// A cost matrix: a vector (the diagonal) or a full matrix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum CostMatrix {
    /// Diagonal entries.
    Diagonal(Vec<f64>),
    /// Rows of a full matrix.
    Full(Rows),
}

/// The terminal cost: `"dare"` (the solution of the discrete algebraic Riccati equation of
/// (A₀, B₀, Q, R)) or a matrix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TerminalCost {
    /// `"dare"`.
    Keyword(String),
    /// A matrix.
    Matrix(CostMatrix),
}

/// The projection of the C3 ADMM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProjectionName {
    /// The exact big-M MIQP (branch-and-bound).
    Miqp,
    /// The C3+ closed form.
    C3plus,
    /// The QP relaxation C3QP.
    Qp,
}

/// An LCS task file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LcsTaskConfig {
    /// Task name (run folders are named after it).
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Must be `"lcs"`.
    pub model: String,
    /// Plant steps of `lcs.dt` to simulate, >= 1.
    pub steps: u32,
    /// The system.
    pub lcs: LcsMatrices,
    /// The MPC cost.
    pub cost: LcsCost,
    /// The C3 options.
    pub c3: LcsC3,
    /// The initial state.
    pub initial: LcsInitial,
    /// Pass criterion of the run, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success: Option<LcsSuccess>,
    /// Absolute path of this file (set when loaded).
    #[serde(skip)]
    pub source: PathBuf,
}

/// The LCS matrices (time invariant).
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LcsMatrices {
    /// Time step of one LCS step, s, > 0.
    pub dt: f64,
    /// n × n.
    pub A: Rows,
    /// n × k.
    pub B: Rows,
    /// n × m.
    pub D: Rows,
    /// n.
    pub d: Vec<f64>,
    /// m × n.
    pub E: Rows,
    /// m × m.
    pub F: Rows,
    /// m × k.
    pub H: Rows,
    /// m.
    pub c: Vec<f64>,
}

/// The MPC cost of Diss. eq. 5.5 (plus the target x_des).
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LcsCost {
    /// Horizon N (knots), >= 1.
    pub horizon: u32,
    /// State cost Q (knots 0..N−1), n or n × n.
    pub Q: CostMatrix,
    /// Input cost R, k or k × k.
    pub R: CostMatrix,
    /// Terminal cost Q_N: `"dare"`, n or n × n.
    pub QN: TerminalCost,
    /// Target state (default 0), n.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_des: Option<Vec<f64>>,
}

fn yes() -> bool {
    true
}
fn big_m() -> f64 {
    1000.0
}
fn alpha() -> f64 {
    0.01
}

/// C3 options (c3.md §4.1; defaults are the reference's).
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LcsC3 {
    /// `miqp`, `c3plus` or `qp`.
    pub projection: ProjectionName,
    /// ADMM iterations, >= 1.
    pub admm_iterations: u32,
    /// ρ: growth of G per iteration, > 0.
    pub rho_scale: f64,
    /// diag(G) over [x; λ; u], n + m + k entries >= 0.
    pub G: Vec<f64>,
    /// diag(U) over [x; λ; u].
    pub U: Vec<f64>,
    /// diag(G) over η (C3+ only), m entries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub G_eta: Option<Vec<f64>>,
    /// diag(U) over η (C3+ only), m entries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub U_eta: Option<Vec<f64>>,
    /// End on the QP step (true) or take u, λ from the last projection.
    #[serde(default = "yes")]
    pub end_on_qp_step: bool,
    /// Warm starts per sub-problem.
    #[serde(default = "yes")]
    pub warm_start: bool,
    /// Initialise δ's states with x0.
    #[serde(default = "yes")]
    pub delta_x0: bool,
    /// Big-M of the MIQP, > 0.
    #[serde(default = "big_m")]
    pub big_m: f64,
    /// α of the QP projection, in (0, 1].
    #[serde(default = "alpha")]
    pub qp_alpha: f64,
    /// Penalise u − u_prev instead of u.
    #[serde(default = "yes")]
    pub penalize_input_change: bool,
    /// scale_lcs.
    #[serde(default = "yes")]
    pub scale_lcs: bool,
    /// Project the knots in parallel.
    #[serde(default = "yes")]
    pub parallel: bool,
    /// Input bounds (k), optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u_min: Option<Vec<f64>>,
    /// Input bounds (k), optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u_max: Option<Vec<f64>>,
    /// State bounds (n, knots 1..N−1), optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_min: Option<Vec<f64>>,
    /// State bounds (n, knots 1..N−1), optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_max: Option<Vec<f64>>,
}

/// The initial state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LcsInitial {
    /// x(0), n entries.
    pub x: Vec<f64>,
}

/// Pass criterion: every |x_j| <= `state_box` for `hold_steps` consecutive steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LcsSuccess {
    /// Half-width of the box around 0, > 0.
    pub state_box: f64,
    /// Consecutive steps inside, >= 1.
    pub hold_steps: u32,
}

impl LcsTaskConfig {
    /// (n, m, k).
    pub fn dims(&self) -> (usize, usize, usize) {
        let l = &self.lcs;
        (
            l.A.len(),
            l.D.first().map_or(0, Vec::len),
            l.B.first().map_or(0, Vec::len),
        )
    }

    /// The task as TOML (for `resolved.toml`).
    pub fn resolved_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }
}

/// True if the file declares `model = "lcs"`.
pub(crate) fn is_lcs(doc: &Document) -> bool {
    doc.table.get("model").and_then(|v| v.as_str()) == Some("lcs")
}

fn check_rows(c: &mut Checker, path: KeyPath, rows: &Rows, shape: (usize, usize), what: &str) {
    let name = path.to_string();
    for (i, r) in rows.iter().enumerate() {
        for (j, v) in r.iter().enumerate() {
            if !v.is_finite() {
                c.value(
                    path.join(i).join(j),
                    format!("{name}[{i}][{j}] = {v} is not finite"),
                    "a finite number",
                );
            }
        }
    }
    let cols = rows.first().map_or(0, Vec::len);
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != cols) {
        c.value(
            path.join(i),
            format!(
                "row {i} of {name} has {} entries, row 0 has {cols}",
                r.len()
            ),
            "rows of equal length",
        );
        return;
    }
    if (rows.len(), cols) != shape {
        c.value(
            path,
            format!(
                "{name} is {}×{cols}, expected {}×{}",
                rows.len(),
                shape.0,
                shape.1
            ),
            what.to_string(),
        );
    }
}

fn check_vec(c: &mut Checker, path: KeyPath, v: &[f64], len: usize, what: &str) {
    let name = path.to_string();
    if v.len() != len {
        c.value(
            path.clone(),
            format!("{name} has {} entries, expected {len}", v.len()),
            what.to_string(),
        );
    }
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            c.value(
                path.join(i),
                format!("{name}[{i}] = {x} is not finite"),
                "a finite number",
            );
        }
    }
}

fn check_cost(c: &mut Checker, path: KeyPath, m: &CostMatrix, n: usize, what: &str) {
    match m {
        CostMatrix::Diagonal(v) => {
            check_vec(
                c,
                path.clone(),
                v,
                n,
                &format!("{n} diagonal entries ({what})"),
            );
            for (i, x) in v.iter().enumerate() {
                if *x < 0.0 {
                    c.value(
                        path.join(i),
                        format!("{path}[{i}] = {x} is negative"),
                        "a positive semidefinite cost",
                    );
                }
            }
        }
        CostMatrix::Full(r) => check_rows(
            c,
            path,
            r,
            (n, n),
            &format!("a {n}×{n} matrix or {n} diagonal entries ({what})"),
        ),
    }
}

fn check_weights(c: &mut Checker, path: KeyPath, v: &[f64], len: usize, what: &str) {
    check_vec(c, path.clone(), v, len, what);
    for (i, x) in v.iter().enumerate() {
        if *x < 0.0 {
            c.value(
                path.join(i),
                format!("{path}[{i}] = {x} is negative"),
                ">= 0",
            );
        }
    }
}

/// Checks an LCS task document.
pub(crate) fn check(doc: &Document) -> (Option<LcsTaskConfig>, Vec<ConfigError>) {
    let decoded = doc.decode::<LcsTaskConfig>();
    let mut issues = decoded.issues;
    let mut out = None;
    if let Some(mut t) = decoded.value {
        let mut c = Checker::new(decoded.poisoned);
        if t.model != "lcs" {
            c.value(kp!["model"], format!("model `{}`", t.model), "\"lcs\"");
        }
        if t.steps == 0 {
            c.value(kp!["steps"], "steps = 0", "steps >= 1");
        }
        c.positive(kp!["lcs", "dt"], t.lcs.dt);
        let (n, m, k) = t.dims();
        let l = &t.lcs;
        let dims = format!("n = {n} rows of A, m = {m} columns of D, k = {k} columns of B");
        if n == 0 {
            c.value(kp!["lcs", "A"], "A is empty", "an n×n matrix, n >= 1");
        }
        if m == 0 {
            c.value(kp!["lcs", "D"], "D has no columns", "an n×m matrix, m >= 1");
        }
        check_rows(
            &mut c,
            kp!["lcs", "A"],
            &l.A,
            (n, n),
            &format!("n×n ({dims})"),
        );
        check_rows(
            &mut c,
            kp!["lcs", "B"],
            &l.B,
            (n, k),
            &format!("n×k ({dims})"),
        );
        check_rows(
            &mut c,
            kp!["lcs", "D"],
            &l.D,
            (n, m),
            &format!("n×m ({dims})"),
        );
        check_vec(
            &mut c,
            kp!["lcs", "d"],
            &l.d,
            n,
            &format!("n entries ({dims})"),
        );
        check_rows(
            &mut c,
            kp!["lcs", "E"],
            &l.E,
            (m, n),
            &format!("m×n ({dims})"),
        );
        check_rows(
            &mut c,
            kp!["lcs", "F"],
            &l.F,
            (m, m),
            &format!("m×m ({dims})"),
        );
        check_rows(
            &mut c,
            kp!["lcs", "H"],
            &l.H,
            (m, k),
            &format!("m×k ({dims})"),
        );
        check_vec(
            &mut c,
            kp!["lcs", "c"],
            &l.c,
            m,
            &format!("m entries ({dims})"),
        );

        let co = &t.cost;
        if co.horizon == 0 {
            c.value(kp!["cost", "horizon"], "horizon = 0", "horizon >= 1");
        }
        check_cost(&mut c, kp!["cost", "Q"], &co.Q, n, &format!("n = {n}"));
        check_cost(&mut c, kp!["cost", "R"], &co.R, k, &format!("k = {k}"));
        match &co.QN {
            TerminalCost::Keyword(s) if s == "dare" => {}
            TerminalCost::Keyword(s) => c.value(
                kp!["cost", "QN"],
                format!("QN = \"{s}\""),
                "\"dare\" or a matrix",
            ),
            TerminalCost::Matrix(mat) => {
                check_cost(&mut c, kp!["cost", "QN"], mat, n, &format!("n = {n}"))
            }
        }
        if let Some(x) = &co.x_des {
            check_vec(&mut c, kp!["cost", "x_des"], x, n, &format!("n = {n}"));
        }

        let o = &t.c3;
        if o.admm_iterations == 0 {
            c.value(kp!["c3", "admm_iterations"], "admm_iterations = 0", ">= 1");
        }
        c.positive(kp!["c3", "rho_scale"], o.rho_scale);
        c.positive(kp!["c3", "big_m"], o.big_m);
        if !(o.qp_alpha > 0.0 && o.qp_alpha <= 1.0) {
            c.value(
                kp!["c3", "qp_alpha"],
                format!("qp_alpha = {}", o.qp_alpha),
                "0 < qp_alpha <= 1",
            );
        }
        let zw = format!("n + m + k = {} entries over z = [x; λ; u]", n + m + k);
        check_weights(&mut c, kp!["c3", "G"], &o.G, n + m + k, &zw);
        check_weights(&mut c, kp!["c3", "U"], &o.U, n + m + k, &zw);
        for (key, v) in [("G_eta", &o.G_eta), ("U_eta", &o.U_eta)] {
            match v {
                Some(v) => check_weights(&mut c, kp!["c3", key], v, m, &format!("m = {m}")),
                None if o.projection == ProjectionName::C3plus => c.value(
                    kp!["c3", "projection"],
                    format!("projection = \"c3plus\" needs c3.{key}"),
                    format!("c3.{key} with m = {m} entries (weights of η)"),
                ),
                None => {}
            }
        }
        if o.projection == ProjectionName::Qp && l.F.len() == m && l.F.iter().all(|r| r.len() == m)
        {
            let f = nalgebra::DMatrix::from_fn(m, m, |i, j| 0.5 * (l.F[i][j] + l.F[j][i]));
            let min = f.symmetric_eigenvalues().min();
            if min < -1e-12 * f.amax().max(1.0) {
                c.value(
                    kp!["lcs", "F"],
                    format!(
                        "projection = \"qp\" needs F positive semidefinite (λ_min = {min:.3e})"
                    ),
                    "an F with positive semidefinite symmetric part, or another projection",
                );
            }
        }
        for (key, v, len) in [
            ("u_min", &o.u_min, k),
            ("u_max", &o.u_max, k),
            ("x_min", &o.x_min, n),
            ("x_max", &o.x_max, n),
        ] {
            if let Some(v) = v {
                check_vec(&mut c, kp!["c3", key], v, len, &format!("{len} entries"));
            }
        }
        for (lo, hi, key) in [(&o.u_min, &o.u_max, "u_max"), (&o.x_min, &o.x_max, "x_max")] {
            if let (Some(lo), Some(hi)) = (lo, hi) {
                if let Some(i) = (0..lo.len().min(hi.len())).find(|&i| lo[i] > hi[i]) {
                    c.value(
                        kp!["c3", key, i],
                        format!("{key}[{i}] = {} is below the lower bound {}", hi[i], lo[i]),
                        "lower <= upper",
                    );
                }
            }
        }
        check_vec(
            &mut c,
            kp!["initial", "x"],
            &t.initial.x,
            n,
            &format!("n = {n}"),
        );
        if let Some(s) = &t.success {
            c.positive(kp!["success", "state_box"], s.state_box);
            if s.hold_steps == 0 {
                c.value(kp!["success", "hold_steps"], "hold_steps = 0", ">= 1");
            }
        }
        issues.extend(c.into_issues());
        if issues.is_empty() {
            t.source = absolute(&doc.file);
            out = Some(t);
        }
    }
    (out, issues.iter().map(|i| doc.locate(i)).collect())
}
