//! The MPC model of the Franka tray tasks (Diss. §5.4.1, Fig. 5.4; c3.md §7): the end effector
//! as a free point mass (3 translational DOF) driven by the forces u_lcs, the tray as a free
//! rigid body, the supports (or the wall) fixed. State ordering exactly as Diss. 5.4.1, so the
//! cost diagonals of Tables 5.3/5.4 apply index for index:
//!
//! ```text
//! q_lcs = [ee_x, ee_y, ee_z, tray_qw, tray_qx, tray_qy, tray_qz, tray_x, tray_y, tray_z]   (10)
//! v_lcs = [ee_vx, ee_vy, ee_vz, tray_ωx, tray_ωy, tray_ωz, tray_vx, tray_vy, tray_vz]     (9)
//! u_lcs = [u_x, u_y, u_z]                                                                   (3)
//! ```
//!
//! all world frame. Dynamics: m_e v̇_e = u + m_e g, I_W ω̇ + ω × I_W ω = τ_c (I_W = R I_B Rᵀ),
//! m_t v̇_t = m_t g + contact forces. Contacts, in order (c3.md §7.1): the end-effector points
//! (spheres, plate frame = world-aligned since the end effector only translates) vs the tray
//! cylinder, then the support points (world-fixed spheres) vs the tray, then the tray vs the
//! wall box; geometry in closed form ([`super::contact_geometry`]). J_rel = J_A − J_B with
//! J = [I₃ 0 0] for an end-effector point and J = [0, −[c − p_t]×, I₃] for a tray point c.
//! [`TrayModel::lcs`] linearises at the current state (∂f/∂v analytic, ∂f/∂q of the
//! gyroscopic term by central differences over the raw quaternion, which is zero at ω = 0) and
//! builds the knot with [`super::lcs_factory::formulate`], repeated over the horizon. With a
//! `contact_cutoff` (this project's, not the dissertation's), the contacts farther apart than
//! it at that state are taken out of the knot ([`super::lcs::LcsKnot::disable_pairs`]): the
//! projection cannot then give a lifted tray forces from supports far below it by moving its
//! cheap copy of the tray onto them.
//!
//! [`tray_target`] is the quaternion-error handling of Diss. 5.7.6: the target quaternion is
//! put in the current one's hemisphere (q and −q are the same rotation, and the cost on the
//! raw components would otherwise see a large error), and the target tray angular velocity is
//! set proportional to the angle-axis orientation error.

use super::contact_geometry::{
    cylinder_box, quat_rate_map, rotation, skew, sphere_cylinder, unit_quaternion, AaBox, Cylinder,
    PairGeometry,
};
use super::lcs::Lcs;
use super::lcs_factory::{formulate, ContactJacobian, ContactModel, Linearization};
use super::C3Error;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3, Vector4};

/// Positions of the tray LCS.
pub const NQ: usize = 10;
/// Velocities of the tray LCS.
pub const NV: usize = 9;
/// Inputs of the tray LCS.
pub const NU: usize = 3;
/// States n = n_q + n_v.
pub const NX: usize = NQ + NV;

/// Parameters of the tray MPC model.
#[derive(Clone, Debug, PartialEq)]
pub struct TrayModel {
    /// End-effector mass (kg, Table 5.2: 0.37).
    pub ee_mass: f64,
    /// Tray mass (kg, Table 5.2: 1).
    pub tray_mass: f64,
    /// Tray principal inertia about its centre, body frame (kg m²).
    pub tray_inertia: Vector3<f64>,
    /// Tray cylinder radius (m).
    pub tray_radius: f64,
    /// Tray cylinder half-length (m).
    pub tray_half_length: f64,
    /// Contact-point centres on the end effector, relative to its origin (m).
    pub ee_points: Vec<Vector3<f64>>,
    /// Support contact-point centres (world, m).
    pub support_points: Vec<Vector3<f64>>,
    /// Radius of every contact-point sphere (m).
    pub point_radius: f64,
    /// The wall, if any.
    pub wall: Option<AaBox>,
    /// Friction tray / end effector.
    pub mu_ee: f64,
    /// Friction tray / supports.
    pub mu_supports: f64,
    /// Friction tray / wall.
    pub mu_wall: f64,
    /// Friction directions nd per contact (2 → 4 rays).
    pub friction_directions: usize,
    /// Contact formulation.
    pub contact_model: ContactModel,
    /// Gravity (m/s², positive).
    pub gravity: f64,
    /// Contacts whose signed distance at the linearisation state exceeds this (m) carry no
    /// force over the horizon ([`super::lcs::LcsKnot::disable_pairs`]); `None`: all can.
    pub contact_cutoff: Option<f64>,
}

/// One contact of the model at a state.
#[derive(Clone, Debug, PartialEq)]
pub struct TrayContact {
    /// Geometry of the pair.
    pub geometry: PairGeometry,
    /// J_A − J_B, 3 × 9.
    pub j_rel: DMatrix<f64>,
    /// Friction coefficient.
    pub mu: f64,
}

/// Rows of a body-fixed tray point c: ṗ_c = v_t + ω × (c − p_t).
fn tray_point_jacobian(c: &Vector3<f64>, p_t: &Vector3<f64>) -> DMatrix<f64> {
    let mut j = DMatrix::zeros(3, NV);
    j.view_mut((0, 3), (3, 3)).copy_from(&(-skew(&(c - p_t))));
    j.view_mut((0, 6), (3, 3)).copy_from(&Matrix3::identity());
    j
}

impl TrayModel {
    /// Number of contacts.
    pub fn num_contacts(&self) -> usize {
        self.ee_points.len() + self.support_points.len() + usize::from(self.wall.is_some())
    }

    /// Contact names in the order of λ: `ee_0`.. (the end-effector points), `support_0`..,
    /// then `wall` if there is one.
    pub fn contact_names(&self) -> Vec<String> {
        let ee = (0..self.ee_points.len()).map(|i| format!("ee_{i}"));
        let sup = (0..self.support_points.len()).map(|i| format!("support_{i}"));
        ee.chain(sup)
            .chain(self.wall.iter().map(|_| "wall".to_owned()))
            .collect()
    }

    /// Each contact's normal force (N) in the unscaled force vector `lambda` (m entries): the
    /// sum of its Anitescu rays (each ray is n + μ t_j, so the rays' normal parts add up), or
    /// its Stewart–Trinkle λ_n.
    pub fn normal_forces(&self, lambda: &[f64]) -> Vec<f64> {
        let nc = self.num_contacts();
        match self.contact_model {
            ContactModel::Anitescu => {
                let rays = 2 * self.friction_directions;
                lambda
                    .chunks(rays)
                    .take(nc)
                    .map(|r| r.iter().sum())
                    .collect()
            }
            ContactModel::StewartTrinkle => lambda[nc..2 * nc].to_vec(),
        }
    }

    /// Number of complementarity pairs m.
    pub fn num_lambda(&self) -> usize {
        self.contact_model
            .num_lambda(self.num_contacts(), self.friction_directions)
    }

    /// Checks the parameters.
    pub fn check(&self) -> Result<(), C3Error> {
        let pos = [
            ("ee_mass", self.ee_mass),
            ("tray_mass", self.tray_mass),
            ("tray_radius", self.tray_radius),
            ("tray_half_length", self.tray_half_length),
            ("gravity", self.gravity),
            ("tray_inertia[0]", self.tray_inertia[0]),
            ("tray_inertia[1]", self.tray_inertia[1]),
            ("tray_inertia[2]", self.tray_inertia[2]),
        ];
        for (what, v) in pos {
            if !(v > 0.0 && v.is_finite()) {
                return Err(C3Error::Setting(format!(
                    "tray model {what} must be > 0, got {v}"
                )));
            }
        }
        for (what, v) in [
            ("point_radius", self.point_radius),
            ("mu_ee", self.mu_ee),
            ("mu_supports", self.mu_supports),
            ("mu_wall", self.mu_wall),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(C3Error::Setting(format!(
                    "tray model {what} must be >= 0, got {v}"
                )));
            }
        }
        if self.friction_directions < 2 {
            return Err(C3Error::Setting(format!(
                "tray model friction_directions must be >= 2, got {}",
                self.friction_directions
            )));
        }
        if self.num_contacts() == 0 {
            return Err(C3Error::Setting("tray model has no contacts".into()));
        }
        Ok(())
    }

    /// The tray cylinder at positions q.
    pub fn tray_cylinder(&self, q: &DVector<f64>) -> Cylinder {
        Cylinder {
            center: Vector3::new(q[7], q[8], q[9]),
            rotation: rotation(&Vector4::new(q[3], q[4], q[5], q[6])),
            radius: self.tray_radius,
            half_length: self.tray_half_length,
        }
    }

    /// The contacts at positions q (Fig. 5.4 order: end effector, supports, wall).
    pub fn contacts(&self, q: &DVector<f64>) -> Vec<TrayContact> {
        let cyl = self.tray_cylinder(q);
        let p_e = Vector3::new(q[0], q[1], q[2]);
        let mut out = Vec::with_capacity(self.num_contacts());
        for r in &self.ee_points {
            let g = sphere_cylinder(&(p_e + r), self.point_radius, &cyl);
            let mut j = -tray_point_jacobian(&g.on_b, &cyl.center);
            for i in 0..3 {
                j[(i, i)] += 1.0;
            }
            out.push(TrayContact {
                geometry: g,
                j_rel: j,
                mu: self.mu_ee,
            });
        }
        for p in &self.support_points {
            let g = sphere_cylinder(p, self.point_radius, &cyl);
            out.push(TrayContact {
                geometry: g,
                j_rel: -tray_point_jacobian(&g.on_b, &cyl.center),
                mu: self.mu_supports,
            });
        }
        if let Some(wall) = &self.wall {
            let g = cylinder_box(&cyl, wall);
            out.push(TrayContact {
                geometry: g,
                j_rel: tray_point_jacobian(&g.on_a, &cyl.center),
                mu: self.mu_wall,
            });
        }
        out
    }

    /// World inertia of the tray R I_B Rᵀ.
    fn world_inertia(&self, quat: &Vector4<f64>) -> Matrix3<f64> {
        let r = rotation(quat);
        r * Matrix3::from_diagonal(&self.tray_inertia) * r.transpose()
    }

    /// Mass matrix blkdiag(m_e I, I_W, m_t I).
    pub fn mass_matrix(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(NV, NV);
        for i in 0..3 {
            m[(i, i)] = self.ee_mass;
            m[(6 + i, 6 + i)] = self.tray_mass;
        }
        let iw = self.world_inertia(&Vector4::new(q[3], q[4], q[5], q[6]));
        m.view_mut((3, 3), (3, 3)).copy_from(&iw);
        m
    }

    /// Free accelerations f(q, v, u) = v̇ without contact.
    pub fn accelerations(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        u: &DVector<f64>,
    ) -> DVector<f64> {
        let iw = self.world_inertia(&Vector4::new(q[3], q[4], q[5], q[6]));
        let w = Vector3::new(v[3], v[4], v[5]);
        let wdot = -iw.try_inverse().expect("inertia is positive") * w.cross(&(iw * w));
        let mut f = DVector::zeros(NV);
        for i in 0..3 {
            f[i] = u[i] / self.ee_mass;
            f[3 + i] = wdot[i];
        }
        f[2] -= self.gravity;
        f[8] -= self.gravity;
        f
    }

    /// N(q) (10 × 9) and N⁺(q) (9 × 10), both at the normalised quaternion.
    pub fn velocity_maps(&self, q: &DVector<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
        let quat = unit_quaternion(&Vector4::new(q[3], q[4], q[5], q[6]));
        let qv = Vector4::new(quat.w, quat.i, quat.j, quat.k);
        let nquat = quat_rate_map(&qv);
        let mut n = DMatrix::zeros(NQ, NV);
        let mut np = DMatrix::zeros(NV, NQ);
        for i in 0..3 {
            n[(i, i)] = 1.0;
            n[(7 + i, 6 + i)] = 1.0;
            np[(i, i)] = 1.0;
            np[(6 + i, 7 + i)] = 1.0;
        }
        n.view_mut((3, 3), (4, 3)).copy_from(&nquat);
        np.view_mut((3, 3), (3, 4))
            .copy_from(&(nquat.transpose() * 4.0));
        (n, np)
    }

    /// The smooth model linearised at x* = [q*; v*] (f is affine in u, so u* = 0).
    pub fn linearize(&self, x: &DVector<f64>) -> Linearization {
        let q = x.rows(0, NQ).into_owned();
        let v = x.rows(NQ, NV).into_owned();
        let u0 = DVector::zeros(NU);
        let f = self.accelerations(&q, &v, &u0);
        let mut jf_q = DMatrix::zeros(NV, NQ);
        // Gyroscopic term: depends on the quaternion only through I_W, zero at ω = 0.
        let w = Vector3::new(v[3], v[4], v[5]);
        if w.norm() > 0.0 {
            let h = 1e-6;
            for c in 3..7 {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[c] += h;
                qm[c] -= h;
                let d = (self.accelerations(&qp, &v, &u0) - self.accelerations(&qm, &v, &u0))
                    / (2.0 * h);
                jf_q.column_mut(c).copy_from(&d);
            }
        }
        let mut jf_v = DMatrix::zeros(NV, NV);
        let iw = self.world_inertia(&Vector4::new(q[3], q[4], q[5], q[6]));
        let iwinv = iw.try_inverse().expect("inertia is positive");
        // ∂/∂ω of −I⁻¹ (ω × I ω) = −I⁻¹ ([ω]× I − [I ω]×).
        let dw = -iwinv * (skew(&w) * iw - skew(&(iw * w)));
        jf_v.view_mut((3, 3), (3, 3)).copy_from(&dw);
        let mut jf_u = DMatrix::zeros(NV, NU);
        for i in 0..3 {
            jf_u[(i, i)] = 1.0 / self.ee_mass;
        }
        let d_v = &f - &jf_q * &q - &jf_v * &v;
        let (nq, nq_plus) = self.velocity_maps(&q);
        Linearization {
            M: self.mass_matrix(&q),
            jf_q,
            jf_v,
            jf_u,
            d_v,
            nq,
            nq_plus,
            q_star: q,
        }
    }

    /// The contacts at x as the factory's input.
    pub fn contact_jacobians(&self, x: &DVector<f64>) -> Vec<ContactJacobian> {
        let q = x.rows(0, NQ).into_owned();
        self.contacts(&q)
            .into_iter()
            .map(|c| ContactJacobian {
                phi: c.geometry.phi,
                normal: c.geometry.normal,
                j_rel: c.j_rel,
                mu: c.mu,
            })
            .collect()
    }

    /// The LCS linearised at the state x (19), its knot repeated `horizon` times with step dt.
    pub fn lcs(&self, x: &DVector<f64>, horizon: usize, dt: f64) -> Result<Lcs, C3Error> {
        if x.len() != NX || !x.iter().all(|v| v.is_finite()) {
            return Err(C3Error::Setting(format!(
                "tray state must have {NX} finite entries, got {}",
                x.len()
            )));
        }
        let lin = self.linearize(x);
        let contacts = self.contact_jacobians(x);
        let mut knot = formulate(
            &lin,
            &contacts,
            self.contact_model,
            self.friction_directions,
            dt,
        )?;
        if let Some(cutoff) = self.contact_cutoff {
            let far: Vec<usize> = contacts
                .iter()
                .enumerate()
                .filter(|(_, c)| c.phi > cutoff)
                .flat_map(|(i, _)| {
                    self.contact_model
                        .pairs_of(i, contacts.len(), self.friction_directions)
                })
                .collect();
            knot.disable_pairs(&far);
        }
        Lcs::time_invariant(knot, horizon, dt)
    }
}

/// The MPC target of Diss. 5.7.6 for the current state `x`: `x_des` with its tray quaternion
/// flipped into the hemisphere of the current one, and, if `orientation_gain` is given, the
/// target tray angular velocity k·θ·axis of the rotation from the current orientation to the
/// target (world frame).
pub fn tray_target(
    x: &DVector<f64>,
    x_des: &DVector<f64>,
    orientation_gain: Option<f64>,
) -> DVector<f64> {
    let mut t = x_des.clone();
    let cur = Vector4::new(x[3], x[4], x[5], x[6]);
    let mut des = Vector4::new(x_des[3], x_des[4], x_des[5], x_des[6]);
    if cur.dot(&des) < 0.0 {
        des = -des;
        for i in 0..4 {
            t[3 + i] = des[i];
        }
    }
    if let Some(k) = orientation_gain {
        // World-frame error rotation R_err = R_des R_curᵀ, as angle-axis.
        let err = unit_quaternion(&des) * unit_quaternion(&cur).inverse();
        let aa = err.scaled_axis();
        for i in 0..3 {
            t[NQ + 3 + i] = k * aa[i];
        }
    }
    t
}
