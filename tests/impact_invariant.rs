//! The impact-invariant projection (Diss. 4.2) on the real Cassie controller model
//! (`robots/cassie_fixed_springs.toml`, nv = 18) at the `standing` pose with random velocities:
//! the projected output velocity error does not change under any impulse through the feet, the
//! impact-invariant subspace has the dimensions of Diss. 4.2.2, and a tick allocates nothing.

#![allow(non_snake_case)]

use ctl::control::osc::impact_invariant::{
    Capacity, ImpactInput, ImpactInvariant, ImpactSettings, ImpactStatus, ImpactTiming,
};
use ctl::model::constraints::{BodyPoint, Distance};
use ctl::model::{crba, jacobian, kinematics, Data, Model};
use nalgebra::{DMatrix, DVector, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// Cassie's controller model at the standing pose, with the kinematic terms of one tick.
struct Cassie {
    model: Model,
    data: Data,
    q: DVector<f64>,
    /// The four toe contact points: left front, left rear, right front, right rear.
    toes: [BodyPoint; 4],
    /// The two Achilles-rod loop closures.
    loops: [Distance; 2],
}

impl Cassie {
    fn standing() -> Self {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let robot = ctl::config::load_robot(root.join("robots/cassie_fixed_springs.toml"))
            .expect("robot file loads");
        let model = ctl::task::build_model(&robot).expect("model builds");
        assert_eq!(model.nv, 18);
        let mut q = model.neutral();
        for (name, x) in robot.pose("standing").expect("standing pose") {
            q[model.q_index(&name).expect("coordinate")] = x;
        }
        let p = |frame: &str, x: f64, y: f64, z: f64| {
            BodyPoint::new(&model, frame, &Vector3::new(x, y, z)).expect("frame")
        };
        let front = (-0.0457, 0.112, 0.0);
        let rear = (0.088, 0.0, 0.0);
        let toes = [
            p("toe_left", front.0, front.1, front.2),
            p("toe_left", rear.0, rear.1, rear.2),
            p("toe_right", front.0, front.1, front.2),
            p("toe_right", rear.0, rear.1, rear.2),
        ];
        let rod = |thigh: &str, z: f64, heel: &str| Distance {
            a: p(thigh, 0.0, 0.0, z),
            b: p(heel, 0.11877, -0.01, 0.0),
            length: 0.5012,
        };
        let loops = [
            rod("thigh_left", 0.045, "heel_spring_left"),
            rod("thigh_right", -0.045, "heel_spring_right"),
        ];
        let data = Data::new(&model);
        Self {
            model,
            data,
            q,
            toes,
            loops,
        }
    }

    /// M, and the Jacobians of `toes` (3 rows each) then `loops` (1 row each), stacked.
    fn terms(
        &mut self,
        v: &DVector<f64>,
        toes: &[usize],
        loops: &[usize],
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let (m, d) = (&self.model, &mut self.data);
        kinematics::forward_velocity(m, d, &self.q, v);
        let M = crba::crba_at(m, d).clone();
        let mut J = DMatrix::zeros(3 * toes.len() + loops.len(), m.nv);
        let mut scratch = DMatrix::zeros(3, m.nv);
        for (i, &t) in toes.iter().enumerate() {
            self.toes[t].jacobian(m, d, &mut J, 3 * i);
        }
        for (i, &l) in loops.iter().enumerate() {
            self.loops[l].jacobian(m, d, &mut J, 3 * toes.len() + i, &mut scratch);
        }
        (M, J)
    }

    /// J_y (12 × 18): pelvis orientation and position (6), the left (swing) foot's rear point
    /// relative to the pelvis (3), the left toe joint angle (1), both hip yaw angles (2).
    fn outputs(&self) -> DMatrix<f64> {
        let (m, d) = (&self.model, &self.data);
        let mut J = DMatrix::zeros(12, m.nv);
        jacobian::frame(m, d, m.frame_id("pelvis").expect("pelvis"), &mut J, 0);
        self.toes[1].jacobian(m, d, &mut J, 6);
        for r in 0..3 {
            let rel = J.row(6 + r) - J.row(3 + r);
            J.set_row(6 + r, &rel);
        }
        for (r, joint) in ["toe_left", "hip_yaw_left", "hip_yaw_right"]
            .iter()
            .enumerate()
        {
            J[(9 + r, m.joint_v_index(joint).expect("joint"))] = 1.0;
        }
        J
    }
}

fn random_vector(rng: &mut ChaCha8Rng, n: usize, scale: f64) -> DVector<f64> {
    DVector::from_fn(n, |_, _| rng.random_range(-scale..scale))
}

fn rows(J: &DMatrix<f64>, rows: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), J.ncols(), |i, j| J[(rows[i], j)])
}

/// Projected error at α = 1 for velocity `v`.
fn projected(
    ii: &mut ImpactInvariant,
    M: &DMatrix<f64>,
    J_y: &DMatrix<f64>,
    J_l: &DMatrix<f64>,
    J_h: &DMatrix<f64>,
    v: &DVector<f64>,
    ydot_des: &DVector<f64>,
) -> (DVector<f64>, DVector<f64>) {
    let err = ydot_des - J_y * v;
    let input = ImpactInput {
        mass: M.as_view(),
        j_y: J_y.as_view(),
        j_lambda: J_l.as_view(),
        j_h: J_h.as_view(),
        v: v.as_view(),
        ydot_err: err.as_view(),
    };
    assert_eq!(ii.project(&input, 1.0).unwrap(), ImpactStatus::Projected);
    (ii.ydot_error().into_owned(), ii.v_proj().into_owned())
}

fn capacity(ny: usize, nl: usize, nh: usize) -> Capacity {
    Capacity {
        nv: 18,
        max_ny: ny,
        max_nlambda: nl,
        max_nh: nh,
    }
}

#[test]
fn cassie_projected_error_ignores_any_impulse_through_the_feet() {
    let mut cassie = Cassie::standing();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    // J_λ = the 4 toe points (12 rows, rank 10); no J_h
    let mut ii = ImpactInvariant::new(ImpactSettings::default(), capacity(12, 12, 0)).unwrap();
    for _ in 0..8 {
        let v = random_vector(&mut rng, 18, 1.0);
        let (M, J_l) = cassie.terms(&v, &[0, 1, 2, 3], &[]);
        let J_y = cassie.outputs();
        let J_h = DMatrix::zeros(0, 18);
        let ydot_des = random_vector(&mut rng, 12, 1.0);
        let (e0, _) = projected(&mut ii, &M, &J_y, &J_l, &J_h, &v, &ydot_des);
        let raw = &ydot_des - &J_y * &v;
        assert!(e0.norm() < raw.norm());
        // two points per rigid foot: 5 independent impulse rows each
        assert_eq!(ii.ranks().impulses, 10);
        let X = M.clone().cholesky().unwrap().solve(&J_l.transpose());
        for _ in 0..4 {
            // landing-sized impulses (N s)
            let Lambda = random_vector(&mut rng, 12, 20.0);
            let v1 = &v + &X * &Lambda;
            let jump = (&J_y * (&v1 - &v)).norm();
            assert!(jump > 0.1, "the impulse must move the outputs ({jump})");
            let (e1, _) = projected(&mut ii, &M, &J_y, &J_l, &J_h, &v1, &ydot_des);
            assert!(
                (&e1 - &e0).norm() < 1e-9 * (1.0 + jump),
                "projected error moved by {} for an output jump of {jump}",
                (&e1 - &e0).norm()
            );
        }
    }
}

#[test]
fn cassie_single_foot_landing_with_stance_foot_and_loops() {
    // walking: the left foot lands while the right foot stands. J_λ = both feet and both loop
    // closures (all constraints active after the impact), J_h = right foot and loops (active
    // before and after, footnote 5)
    let mut cassie = Cassie::standing();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut ii = ImpactInvariant::new(ImpactSettings::default(), capacity(12, 14, 8)).unwrap();
    for _ in 0..8 {
        let v = random_vector(&mut rng, 18, 1.0);
        let (M, J_l) = cassie.terms(&v, &[0, 1, 2, 3], &[0, 1]);
        let J_h = rows(&J_l, &[6, 7, 8, 9, 10, 11, 12, 13]);
        let J_y = cassie.outputs();
        let ydot_des = random_vector(&mut rng, 12, 1.0);
        let (e0, v_proj) = projected(&mut ii, &M, &J_y, &J_l, &J_h, &v, &ydot_des);
        // (4.5): the projected velocity satisfies the unambiguous constraints
        assert!((&J_h * &v_proj).norm() < 1e-9 * (1.0 + v.norm()));
        assert_eq!(ii.ranks().constraints, 7); // stance foot 5 + 2 loops
        let X = M.clone().cholesky().unwrap().solve(&J_l.transpose());
        for _ in 0..4 {
            let Lambda = random_vector(&mut rng, 14, 20.0);
            let v1 = &v + &X * &Lambda;
            let jump = (&J_y * (&v1 - &v)).norm();
            let (e1, _) = projected(&mut ii, &M, &J_y, &J_l, &J_h, &v1, &ydot_des);
            assert!((&e1 - &e0).norm() < 1e-9 * (1.0 + jump));
        }
    }
}

#[test]
fn cassie_impact_invariant_subspace_dimensions_of_4_2_2() {
    // With y = q the invariant subspace is R^{nv − nc}: 18 − 7 for one foot (5 + 2 loops),
    // 18 − 12 for both feet (Diss. 4.2.2).
    let mut cassie = Cassie::standing();
    let v = DVector::zeros(18);
    let J_y = DMatrix::identity(18, 18);
    let J_h = DMatrix::zeros(0, 18);
    let err = DVector::zeros(18);
    for (toes, want) in [(vec![0, 1], 11.0), (vec![0, 1, 2, 3], 6.0)] {
        let (M, J_l) = cassie.terms(&v, &toes, &[0, 1]);
        let mut ii =
            ImpactInvariant::new(ImpactSettings::default(), capacity(18, J_l.nrows(), 0)).unwrap();
        let input = ImpactInput {
            mass: M.as_view(),
            j_y: J_y.as_view(),
            j_lambda: J_l.as_view(),
            j_h: J_h.as_view(),
            v: v.as_view(),
            ydot_err: err.as_view(),
        };
        let mut P = DMatrix::zeros(18, 18);
        ii.projector(&input, &mut P).unwrap();
        assert!((P.trace() - want).abs() < 1e-9, "trace {}", P.trace());
        // P M⁻¹ J_λᵀ = 0
        let X = M.clone().cholesky().unwrap().solve(&J_l.transpose());
        assert!((&P * &X).norm() < 1e-10 * X.norm());
    }
}

#[test]
fn a_tick_allocates_nothing() {
    let mut cassie = Cassie::standing();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut ii = ImpactInvariant::new(ImpactSettings::default(), capacity(12, 14, 8)).unwrap();
    let cases: Vec<_> = (0..16)
        .map(|_| {
            let v = random_vector(&mut rng, 18, 1.0);
            let (M, J_l) = cassie.terms(&v, &[0, 1, 2, 3], &[0, 1]);
            let J_h = rows(&J_l, &[6, 7, 8, 9, 10, 11, 12, 13]);
            let J_y = cassie.outputs();
            let err = random_vector(&mut rng, 12, 1.0);
            (M, J_y, J_l, J_h, v, err)
        })
        .collect();
    let t_s = 1.0;
    let before = allocations();
    for (i, (M, J_y, J_l, J_h, v, err)) in cases.iter().enumerate() {
        let input = ImpactInput {
            mass: M.as_view(),
            j_y: J_y.as_view(),
            j_lambda: J_l.as_view(),
            j_h: J_h.as_view(),
            v: v.as_view(),
            ydot_err: err.as_view(),
        };
        let timing = ImpactTiming::at(t_s + 0.008 * (i as f64 - 8.0), t_s);
        let status = ii.update(&timing, &input).unwrap();
        assert_eq!(status, ImpactStatus::Projected);
        std::hint::black_box(ii.ydot_error()[0]);
    }
    assert_eq!(allocations() - before, 0, "allocations in 16 ticks");
}
