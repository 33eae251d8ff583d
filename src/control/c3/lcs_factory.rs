//! The LCS factory (c3.md §1.2–1.5; Diss. §5.4.1 and 5.5.2): one LCS knot from a model
//! linearised at the current state and its contacts.
//!
//! Smooth part (c3.md §1.2): v̇ = f(q, v, u) linearised as Jf_q q + Jf_v v + Jf_u u + d_v with
//! d_v = f* − Jf·[q*; v*; u*]; semi-implicit (symplectic) Euler with forces λ in newtons:
//!
//! ```text
//! v⁺ = v + dt (Jf_q q + Jf_v v + Jf_u u + d_v) + dt M⁻¹ J_cᵀ λ,     q⁺ = q + dt N(q*) v⁺
//! ```
//!
//! Contacts (c3.md §1.3): each contact gives its signed distance φ, unit normal n (from body B
//! to body A), the relative-velocity Jacobian J_rel = J_A − J_B of its witness points (3 × n_v)
//! and μ; the contact frame is Drake's `MakeFromOneVector(n, 0)` ([`contact_frame`]) and the
//! polytope has 2·nd rays at angles π t / nd (nd = 2: 4 rays, [+t₁, −t₁, +t₂, −t₂]).
//!
//! - [`ContactModel::Anitescu`] (c3.md §1.4, Diss. 5.5.2): λ = one magnitude per pyramid edge
//!   n + μ t_j; each row is (1/dt)[φ + J_n N⁺(q − q*)] + (J_n + μ J_tj) v⁺ ≥ 0 ⊥ λ_j ≥ 0.
//! - [`ContactModel::StewartTrinkle`] (c3.md §1.5): λ = [γ; λ_n; λ_t], friction cone,
//!   position-level normal rows φ_lin + dt J_n v⁺ ≥ 0 and maximum-dissipation rows.

use super::lcs::LcsKnot;
use super::C3Error;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The contact formulation of the LCS.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactModel {
    /// Anitescu's convex (pyramid) formulation, 2·nd forces per contact (Diss. 5.5.2).
    Anitescu,
    /// Stewart–Trinkle: 2 + 2·nd complementarity pairs per contact.
    StewartTrinkle,
}

impl ContactModel {
    /// Number of complementarity pairs for `contacts` contacts with `nd` friction directions.
    pub fn num_lambda(&self, contacts: usize, nd: usize) -> usize {
        match self {
            ContactModel::Anitescu => 2 * nd * contacts,
            ContactModel::StewartTrinkle => (2 + 2 * nd) * contacts,
        }
    }

    /// The complementarity pairs (λ indices) of contact `i` of `contacts`, nd friction
    /// directions: its 2·nd rays (Anitescu), or its γ, λ_n and 2·nd λ_t (Stewart–Trinkle).
    pub fn pairs_of(&self, i: usize, contacts: usize, nd: usize) -> Vec<usize> {
        let nt = 2 * nd;
        match self {
            ContactModel::Anitescu => (i * nt..(i + 1) * nt).collect(),
            ContactModel::StewartTrinkle => [i, contacts + i]
                .into_iter()
                .chain(2 * contacts + i * nt..2 * contacts + (i + 1) * nt)
                .collect(),
        }
    }
}

/// One contact at the linearisation point.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactJacobian {
    /// Signed distance φ (m).
    pub phi: f64,
    /// Unit normal from body B to body A (world).
    pub normal: Vector3<f64>,
    /// J_A − J_B: the velocity of A's witness point relative to B's, 3 × n_v.
    pub j_rel: DMatrix<f64>,
    /// Friction coefficient.
    pub mu: f64,
}

/// The smooth model at the linearisation point (c3.md §1.2).
#[allow(non_snake_case)]
#[derive(Clone, Debug, PartialEq)]
pub struct Linearization {
    /// Mass matrix M(q*), n_v × n_v.
    pub M: DMatrix<f64>,
    /// ∂f/∂q, n_v × n_q.
    pub jf_q: DMatrix<f64>,
    /// ∂f/∂v, n_v × n_v.
    pub jf_v: DMatrix<f64>,
    /// ∂f/∂u, n_v × n_u.
    pub jf_u: DMatrix<f64>,
    /// d_v = f(q*, v*, u*) − Jf·[q*; v*; u*].
    pub d_v: DVector<f64>,
    /// N(q*): v → q̇, n_q × n_v.
    pub nq: DMatrix<f64>,
    /// N⁺(q*): q̇ → v, n_v × n_q.
    pub nq_plus: DMatrix<f64>,
    /// q*.
    pub q_star: DVector<f64>,
}

/// Drake's `RotationMatrix::MakeFromOneVector(n, 0)` (c3.md §1.3): columns (n, t₁, t₂).
pub fn contact_frame(n: &Vector3<f64>) -> Matrix3<f64> {
    let i = (0..3)
        .min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
        .expect("three components");
    let (j, k) = ((i + 1) % 3, (i + 2) % 3);
    let s = (1.0 - n[i] * n[i]).max(0.0).sqrt();
    let mut c1 = Vector3::zeros();
    c1[j] = -n[k] / s;
    c1[k] = n[j] / s;
    let mut c2 = Vector3::zeros();
    c2[i] = s;
    c2[j] = -n[i] * n[j] / s;
    c2[k] = -n[i] * n[k] / s;
    Matrix3::from_columns(&[*n, c1, c2])
}

/// The 2·nd tangent rays of the polytope (c3.md §1.3): (cos θ_t t₁ + sin θ_t t₂) and its
/// negative, θ_t = π t / nd, t = 0..nd.
pub fn tangent_rays(n: &Vector3<f64>, nd: usize) -> Vec<Vector3<f64>> {
    let r = contact_frame(n);
    let (t1, t2) = (r.column(1).into_owned(), r.column(2).into_owned());
    let mut rays = Vec::with_capacity(2 * nd);
    for t in 0..nd {
        let th = std::f64::consts::PI * t as f64 / nd as f64;
        let d = t1 * th.cos() + t2 * th.sin();
        rays.push(d);
        rays.push(-d);
    }
    rays
}

/// One LCS knot (c3.md §1.2 A, B, d and §1.4 / §1.5 D, E, F, H, c) with `nd` ≥ 2 friction
/// directions per contact.
pub fn formulate(
    lin: &Linearization,
    contacts: &[ContactJacobian],
    model: ContactModel,
    nd: usize,
    dt: f64,
) -> Result<LcsKnot, C3Error> {
    if nd < 2 {
        return Err(C3Error::Setting(format!(
            "friction directions must be >= 2, got {nd}"
        )));
    }
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(C3Error::Setting(format!("LCS dt must be > 0, got {dt}")));
    }
    let nv = lin.M.nrows();
    let nqd = lin.nq.nrows();
    let nu = lin.jf_u.ncols();
    let n = nqd + nv;
    let minv = lin
        .M
        .clone()
        .cholesky()
        .ok_or_else(|| C3Error::Setting("mass matrix is not positive definite".into()))?
        .inverse();
    let nc = contacts.len();
    let nt = 2 * nd;
    // Rows J_n (nc × nv) and J_t (nc·nt × nv), contact-major.
    let mut jn = DMatrix::zeros(nc, nv);
    let mut jt = DMatrix::zeros(nc * nt, nv);
    for (c, ct) in contacts.iter().enumerate() {
        if ct.j_rel.shape() != (3, nv) {
            return Err(C3Error::Shape {
                what: format!("contact {c} Jacobian"),
                expected: (3, nv),
                got: ct.j_rel.shape(),
            });
        }
        jn.row_mut(c)
            .copy_from(&(ct.normal.transpose() * &ct.j_rel));
        for (r, ray) in tangent_rays(&ct.normal, nd).iter().enumerate() {
            jt.row_mut(c * nt + r)
                .copy_from(&(ray.transpose() * &ct.j_rel));
        }
    }
    // Smooth part.
    let mut a = DMatrix::zeros(n, n);
    let nq_jfq = &lin.nq * &lin.jf_q;
    let nq_jfv = &lin.nq * &lin.jf_v;
    a.view_mut((0, 0), (nqd, nqd))
        .copy_from(&(DMatrix::identity(nqd, nqd) + &nq_jfq * (dt * dt)));
    a.view_mut((0, nqd), (nqd, nv))
        .copy_from(&(&lin.nq * dt + &nq_jfv * (dt * dt)));
    a.view_mut((nqd, 0), (nv, nqd)).copy_from(&(&lin.jf_q * dt));
    a.view_mut((nqd, nqd), (nv, nv))
        .copy_from(&(DMatrix::identity(nv, nv) + &lin.jf_v * dt));
    let mut b = DMatrix::zeros(n, nu);
    b.view_mut((0, 0), (nqd, nu))
        .copy_from(&(&lin.nq * &lin.jf_u * (dt * dt)));
    b.view_mut((nqd, 0), (nv, nu)).copy_from(&(&lin.jf_u * dt));
    let mut d = DVector::zeros(n);
    d.rows_mut(0, nqd)
        .copy_from(&(&lin.nq * &lin.d_v * (dt * dt)));
    d.rows_mut(nqd, nv).copy_from(&(&lin.d_v * dt));
    // Force columns [dt² N M⁻¹ Jᵀ; dt M⁻¹ Jᵀ] of a force Jacobian J (rows).
    let force_cols = |j: &DMatrix<f64>| -> DMatrix<f64> {
        let mj = &minv * j.transpose();
        let mut out = DMatrix::zeros(n, j.nrows());
        out.view_mut((0, 0), (nqd, j.nrows()))
            .copy_from(&(&lin.nq * &mj * (dt * dt)));
        out.view_mut((nqd, 0), (nv, j.nrows()))
            .copy_from(&(&mj * dt));
        out
    };
    // State rows [a_q Jf_q + b_q N⁺, J + dt J Jf_v] for a row block J.
    let knot = match model {
        ContactModel::Anitescu => {
            let m = nc * nt;
            let mut jc = DMatrix::zeros(m, nv);
            let mut etjn = DMatrix::zeros(m, nv);
            let mut etphi = DVector::zeros(m);
            for (c, ct) in contacts.iter().enumerate() {
                for r in 0..nt {
                    let row = c * nt + r;
                    jc.row_mut(row)
                        .copy_from(&(jn.row(c) + jt.row(row) * ct.mu));
                    etjn.row_mut(row).copy_from(&jn.row(c));
                    etphi[row] = ct.phi;
                }
            }
            let dmat = force_cols(&jc);
            let mut e = DMatrix::zeros(m, n);
            let etjn_np = &etjn * &lin.nq_plus;
            e.view_mut((0, 0), (m, nqd))
                .copy_from(&(&jc * &lin.jf_q * dt + &etjn_np / dt));
            e.view_mut((0, nqd), (m, nv))
                .copy_from(&(&jc + &jc * &lin.jf_v * dt));
            let f = &jc * &minv * jc.transpose() * dt;
            let h = &jc * &lin.jf_u * dt;
            let c = &etphi / dt + &jc * &lin.d_v * dt - &etjn_np * &lin.q_star / dt;
            LcsKnot {
                A: a,
                B: b,
                D: dmat,
                d,
                E: e,
                F: f,
                H: h,
                c,
            }
        }
        ContactModel::StewartTrinkle => {
            let m = 2 * nc + nc * nt;
            let mut dmat = DMatrix::zeros(n, m);
            dmat.view_mut((0, nc), (n, nc)).copy_from(&force_cols(&jn));
            dmat.view_mut((0, 2 * nc), (n, nc * nt))
                .copy_from(&force_cols(&jt));
            let mut e = DMatrix::zeros(m, n);
            let mut f = DMatrix::zeros(m, m);
            let mut h = DMatrix::zeros(m, nu);
            let mut c = DVector::zeros(m);
            // γ rows: μ λ_n − Σ λ_t ≥ 0.
            for (ci, ct) in contacts.iter().enumerate() {
                f[(ci, nc + ci)] = ct.mu;
                for r in 0..nt {
                    f[(ci, 2 * nc + ci * nt + r)] = -1.0;
                }
            }
            // λ_n rows: φ + J_n N⁺(q − q*) + dt J_n v⁺ ≥ 0.
            let dt2 = dt * dt;
            let jn_np = &jn * &lin.nq_plus;
            e.view_mut((nc, 0), (nc, nqd))
                .copy_from(&(&jn * &lin.jf_q * dt2 + &jn_np));
            e.view_mut((nc, nqd), (nc, nv))
                .copy_from(&(&jn * dt + &jn * &lin.jf_v * dt2));
            f.view_mut((nc, nc), (nc, nc))
                .copy_from(&(&jn * &minv * jn.transpose() * dt2));
            f.view_mut((nc, 2 * nc), (nc, nc * nt))
                .copy_from(&(&jn * &minv * jt.transpose() * dt2));
            h.view_mut((nc, 0), (nc, nu))
                .copy_from(&(&jn * &lin.jf_u * dt2));
            let phi = DVector::from_iterator(nc, contacts.iter().map(|c| c.phi));
            c.rows_mut(nc, nc)
                .copy_from(&(phi + &jn * &lin.d_v * dt2 - &jn_np * &lin.q_star));
            // λ_t rows: J_t v⁺ + E_tᵀ γ ≥ 0.
            let r0 = 2 * nc;
            e.view_mut((r0, 0), (nc * nt, nqd))
                .copy_from(&(&jt * &lin.jf_q * dt));
            e.view_mut((r0, nqd), (nc * nt, nv))
                .copy_from(&(&jt + &jt * &lin.jf_v * dt));
            for ci in 0..nc {
                for r in 0..nt {
                    f[(r0 + ci * nt + r, ci)] = 1.0;
                }
            }
            f.view_mut((r0, nc), (nc * nt, nc))
                .copy_from(&(&jt * &minv * jn.transpose() * dt));
            f.view_mut((r0, r0), (nc * nt, nc * nt))
                .copy_from(&(&jt * &minv * jt.transpose() * dt));
            h.view_mut((r0, 0), (nc * nt, nu))
                .copy_from(&(&jt * &lin.jf_u * dt));
            c.rows_mut(r0, nc * nt).copy_from(&(&jt * &lin.d_v * dt));
            LcsKnot {
                A: a,
                B: b,
                D: dmat,
                d,
                E: e,
                F: f,
                H: h,
                c,
            }
        }
    };
    knot.check()?;
    Ok(knot)
}
