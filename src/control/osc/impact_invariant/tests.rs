//! Identities of the impact-invariant projection (Diss. (4.3)-(4.12), 4.8.1) on random
//! systems, the blending function (4.11), and the three modes of 4.3.1.

use super::*;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random instance: SPD M with spread-out scales, Jacobians, v and ẏ_des.
struct Problem {
    M: DMatrix<f64>,
    J_y: DMatrix<f64>,
    J_l: DMatrix<f64>,
    J_h: DMatrix<f64>,
    v: DVector<f64>,
    ydot_des: DVector<f64>,
}

fn random_matrix(rng: &mut ChaCha8Rng, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0))
}

fn random_vector(rng: &mut ChaCha8Rng, n: usize) -> DVector<f64> {
    DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0))
}

impl Problem {
    /// `h_rows`: which rows of J_λ are also in J_h (footnote 5: J_h ⊂ J_λ).
    fn new(seed: u64, nv: usize, ny: usize, nl: usize, h_rows: &[usize]) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let b = random_matrix(&mut rng, nv, nv);
        let scales = DVector::from_fn(nv, |i, _| 10f64.powf(i as f64 / nv as f64 * 2.0 - 1.0));
        let M = DMatrix::from_diagonal(&scales)
            * (&b * b.transpose())
            * DMatrix::from_diagonal(&scales)
            + DMatrix::from_diagonal(&scales.map(|s| 0.1 * s * s));
        let J_y = random_matrix(&mut rng, ny, nv);
        let J_l = random_matrix(&mut rng, nl, nv);
        let mut J_h = DMatrix::zeros(h_rows.len(), nv);
        for (i, &r) in h_rows.iter().enumerate() {
            J_h.set_row(i, &J_l.row(r));
        }
        Self {
            M,
            J_y,
            J_l,
            J_h,
            v: random_vector(&mut rng, nv),
            ydot_des: random_vector(&mut rng, ny),
        }
    }

    fn capacity(&self) -> Capacity {
        Capacity {
            nv: self.M.nrows(),
            max_ny: self.J_y.nrows(),
            max_nlambda: self.J_l.nrows(),
            max_nh: self.J_h.nrows(),
        }
    }

    fn ydot_err(&self, v: &DVector<f64>) -> DVector<f64> {
        &self.ydot_des - &self.J_y * v
    }

    /// `M⁻¹ J_λᵀ`.
    fn X(&self) -> DMatrix<f64> {
        self.M
            .clone()
            .cholesky()
            .unwrap()
            .solve(&self.J_l.transpose())
    }
}

fn input<'a>(p: &'a Problem, v: &'a DVector<f64>, err: &'a DVector<f64>) -> ImpactInput<'a> {
    ImpactInput {
        mass: p.M.as_view(),
        j_y: p.J_y.as_view(),
        j_lambda: p.J_l.as_view(),
        j_h: p.J_h.as_view(),
        v: v.as_view(),
        ydot_err: err.as_view(),
    }
}

fn solver(p: &Problem) -> ImpactInvariant {
    ImpactInvariant::new(ImpactSettings::default(), p.capacity()).unwrap()
}

/// Projected error and v_proj at α = 1.
fn project(
    ii: &mut ImpactInvariant,
    p: &Problem,
    v: &DVector<f64>,
) -> (DVector<f64>, DVector<f64>) {
    let err = p.ydot_err(v);
    let status = ii.project(&input(p, v, &err), 1.0).unwrap();
    assert_eq!(status, ImpactStatus::Projected);
    (ii.ydot_error().into_owned(), ii.v_proj().into_owned())
}

fn rel(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).norm() / (1.0 + b.norm())
}

#[test]
fn joint_space_projection_equals_q_of_4_8_1() {
    // y = q (J_y = I), no J_h: the projected error is Q (q̇_des − q̇), Q = I − A(AᵀA)⁻¹Aᵀ
    for (seed, nv, nl) in [(1, 7, 2), (2, 18, 5), (3, 12, 6)] {
        let mut p = Problem::new(seed, nv, nv, nl, &[]);
        p.J_y = DMatrix::identity(nv, nv);
        let A = p.X();
        let AtA_inv = (A.transpose() * &A).try_inverse().unwrap();
        let Q = DMatrix::identity(nv, nv) - &A * &AtA_inv * A.transpose();
        let err = p.ydot_err(&p.v);
        let mut ii = solver(&p);
        let (proj, v_proj) = project(&mut ii, &p, &p.v);
        let e = rel(&proj, &(&Q * &err));
        // the reference squares the condition number (AᵀA)⁻¹; ours works on A
        assert!(e < 1e-9, "seed {seed}: {e:e}");
        // q̇_proj = q̇ + A(AᵀA)⁻¹Aᵀ(q̇_des − q̇)
        let want = &p.v + &A * &AtA_inv * A.transpose() * &err;
        assert!(rel(&v_proj, &want) < 1e-9);
        assert_eq!(ii.ranks().impulses, nl);
        // and the projector is Q
        let mut P = DMatrix::zeros(nv, nv);
        ii.projector(&input(&p, &p.v, &err), &mut P).unwrap();
        assert!((&P - &Q).norm() < 1e-9);
    }
}

#[test]
fn projector_removes_every_impulse_direction() {
    // P M⁻¹ J_λᵀ Λ = 0 (Diss. (4.3)) for J_y = I, and P J_y M⁻¹ J_λᵀ Λ = 0 in output space
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (nv, ny, nl, identity) in [(10, 10, 3, true), (18, 12, 7, false), (9, 4, 3, false)] {
        let mut p = Problem::new(nv as u64, nv, ny, nl, &[]);
        if identity {
            p.J_y = DMatrix::identity(nv, nv);
        }
        let A = &p.J_y * p.X();
        let err = p.ydot_err(&p.v);
        let mut ii = solver(&p);
        let mut P = DMatrix::zeros(ny, ny);
        ii.projector(&input(&p, &p.v, &err), &mut P).unwrap();
        for _ in 0..5 {
            let Lambda = random_vector(&mut rng, nl) * 100.0;
            let dy = &A * &Lambda;
            assert!((&P * &dy).norm() < 1e-12 * dy.norm(), "{nv} {ny} {nl}");
        }
        // an orthogonal projector of rank ny − nλ
        assert!((&P - P.transpose()).norm() < 1e-12);
        assert!((&P * &P - &P).norm() < 1e-12);
        assert!((P.trace() - (ny - nl) as f64).abs() < 1e-10);
    }
}

#[test]
fn projected_error_is_unchanged_by_any_impulse() {
    // v → v + M⁻¹ J_λᵀ Λ leaves ẏ̃_proj unchanged, with and without unambiguous constraints
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (nv, ny, nl, h) in [
        (18, 12, 7, vec![]),
        (18, 12, 7, vec![0, 1, 2]),
        (18, 14, 12, vec![6, 7, 8, 9, 10, 11]),
        (8, 3, 5, vec![4]),
    ] {
        let p = Problem::new(100 + nv as u64 + h.len() as u64, nv, ny, nl, &h);
        let mut ii = solver(&p);
        let (e0, v_proj) = project(&mut ii, &p, &p.v);
        // the constraint (4.5) holds at α = 1: J_h v_proj = 0
        assert!((&p.J_h * &v_proj).norm() < 1e-10 * (1.0 + p.v.norm()));
        let X = p.X();
        for _ in 0..5 {
            let Lambda = random_vector(&mut rng, nl) * 50.0;
            let v1 = &p.v + &X * &Lambda;
            let (e1, _) = project(&mut ii, &p, &v1);
            let scale = 1.0 + (&p.J_y * &X * &Lambda).norm();
            assert!((&e1 - &e0).norm() < 1e-10 * scale, "{nv} {ny} {nl} {h:?}");
        }
    }
}

/// λ of Diss. (4.6) by the pseudo-inverse of its KKT matrix, with the constraint right-hand side
/// −J_h v of (4.5): the reference the null-space solve must match.
fn kkt_reference(p: &Problem, v: &DVector<f64>) -> DVector<f64> {
    let X = p.X();
    let A = &p.J_y * &X;
    let B = &p.J_h * &X;
    let (nl, nh) = (p.J_l.nrows(), p.J_h.nrows());
    let mut K = DMatrix::zeros(nl + nh, nl + nh);
    K.view_mut((0, 0), (nl, nl))
        .copy_from(&(A.transpose() * &A));
    K.view_mut((nl, 0), (nh, nl)).copy_from(&B);
    K.view_mut((0, nl), (nl, nh)).copy_from(&B.transpose());
    let mut rhs = DVector::zeros(nl + nh);
    rhs.rows_mut(0, nl)
        .copy_from(&(A.transpose() * p.ydot_err(v)));
    rhs.rows_mut(nl, nh).copy_from(&(-(&p.J_h * v)));
    let eps = 1e-12 * K.norm();
    let sol = K.pseudo_inverse(eps).unwrap() * rhs;
    sol.rows(0, nl).into_owned()
}

#[test]
fn matches_the_kkt_system_of_4_6() {
    for (nv, ny, nl, h) in [
        (18, 12, 7, vec![0, 3]),
        (12, 9, 6, vec![1, 2, 5]),
        (10, 8, 4, vec![]),
    ] {
        let p = Problem::new(200 + nl as u64, nv, ny, nl, &h);
        let mut ii = solver(&p);
        let (e, _) = project(&mut ii, &p, &p.v);
        let lambda_ref = kkt_reference(&p, &p.v);
        let lambda = DVector::from_column_slice(ii.lambda());
        assert!(rel(&lambda, &lambda_ref) < 1e-9, "{lambda} vs {lambda_ref}");
        let A = &p.J_y * p.X();
        let e_ref = p.ydot_err(&p.v) - &A * &lambda_ref;
        assert!(rel(&e, &e_ref) < 1e-10);
        assert_eq!(ii.ranks().constraints, h.len());
    }
}

#[test]
fn rank_deficient_problems_do_not_blow_up() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // (a) more impact rows than the objectives can see: ny = 3 < nλ = 6, so every output
    // direction can be changed by some impulse and the projected error is 0
    let p = Problem::new(31, 10, 3, 6, &[]);
    let mut ii = solver(&p);
    let (e, _) = project(&mut ii, &p, &p.v);
    assert!(e.norm() < 1e-12 * (1.0 + p.ydot_err(&p.v).norm()));
    assert_eq!(ii.ranks().impulses, 3);
    assert!(ii.lambda().iter().all(|x| x.is_finite()));

    // (b) redundant contact rows (a duplicated and a combined row, as two points on one foot),
    // a zero row, and a J_h with a dependent row: finite, invariant, minimum-norm λ
    let mut p = Problem::new(32, 18, 12, 8, &[]);
    let r0 = p.J_l.row(0).into_owned();
    let r1 = p.J_l.row(1).into_owned();
    p.J_l.set_row(5, &r0);
    p.J_l.set_row(6, &(r0 * 2.0 - r1 * 0.5));
    p.J_l.row_mut(7).fill(0.0);
    p.J_h = DMatrix::zeros(3, 18);
    p.J_h.set_row(0, &p.J_l.row(0));
    p.J_h.set_row(1, &p.J_l.row(5)); // = row 0
    p.J_h.set_row(2, &p.J_l.row(2));
    let mut ii = solver(&p);
    let (e0, v_proj) = project(&mut ii, &p, &p.v);
    assert!(e0.iter().chain(v_proj.iter()).all(|x| x.is_finite()));
    assert_eq!(ii.ranks().constraints, 2);
    assert_eq!(ii.ranks().impulses, 3); // rank 5 of J_λ, 2 fixed by J_h
    let lambda = DVector::from_column_slice(ii.lambda());
    let lambda_ref = kkt_reference(&p, &p.v);
    assert!(rel(&lambda, &lambda_ref) < 1e-8, "{lambda} vs {lambda_ref}");
    assert!((&p.J_h * &v_proj).norm() < 1e-10);
    let X = p.X();
    for _ in 0..5 {
        let v1 = &p.v + &X * (random_vector(&mut rng, 8) * 30.0);
        let (e1, _) = project(&mut ii, &p, &v1);
        assert!(rel(&e1, &e0) < 1e-9);
    }

    // (c) objectives blind to the impulses (A = 0): nothing is removed
    let mut p = Problem::new(33, 6, 3, 2, &[]);
    p.J_l.fill(0.0);
    p.J_l[(0, 5)] = 1.0;
    p.J_l[(1, 5)] = 1.0;
    p.J_y.column_mut(5).fill(0.0);
    p.M = DMatrix::identity(6, 6);
    let mut ii = solver(&p);
    let (e, _) = project(&mut ii, &p, &p.v);
    assert_eq!(ii.ranks().impulses, 0);
    assert!(rel(&e, &p.ydot_err(&p.v)) < 1e-15);
}

#[test]
fn bad_mass_matrix_and_non_finite_input_fall_back_to_no_derivative() {
    let mut p = Problem::new(41, 8, 4, 2, &[0]);
    let err = p.ydot_err(&p.v);
    let mut ii = solver(&p);
    let mut M = p.M.clone();
    M[(3, 3)] = -1.0;
    let mut inp = input(&p, &p.v, &err);
    inp.mass = M.as_view();
    assert_eq!(
        ii.project(&inp, 1.0).unwrap(),
        ImpactStatus::MassNotPositiveDefinite
    );
    assert_eq!(ii.kd_scale(), 0.0);
    assert!(ii.ydot_error().iter().all(|&x| x == 0.0));
    assert_eq!(ii.ydot_error().len(), 4);

    p.J_h[(0, 2)] = f64::NAN;
    assert_eq!(
        ii.project(&input(&p, &p.v, &err), 1.0).unwrap(),
        ImpactStatus::NonFinite
    );
    p.J_h[(0, 2)] = 0.0;
    let mut v = p.v.clone();
    v[1] = f64::NAN;
    assert_eq!(
        ii.project(&input(&p, &v, &err), 1.0).unwrap(),
        ImpactStatus::NonFinite
    );
    assert!(ii.ydot_error().iter().all(|&x| x == 0.0));
    // recovers on good input
    assert_eq!(
        ii.project(&input(&p, &p.v, &err), 1.0).unwrap(),
        ImpactStatus::Projected
    );
    assert_eq!(ii.kd_scale(), 1.0);
}

#[test]
fn sizes_are_checked() {
    let p = Problem::new(51, 8, 4, 2, &[]);
    let err = p.ydot_err(&p.v);
    let mut ii = solver(&p);
    let short = DVector::zeros(3);
    let mut inp = input(&p, &p.v, &err);
    inp.ydot_err = short.as_view();
    assert!(matches!(
        ii.project(&inp, 1.0),
        Err(ImpactError::DimensionMismatch { .. })
    ));
    let big = DMatrix::zeros(3, 8);
    let mut inp = input(&p, &p.v, &err);
    inp.j_lambda = big.as_view();
    assert!(matches!(
        ii.project(&inp, 1.0),
        Err(ImpactError::TooLarge { .. })
    ));
    let mut P = DMatrix::zeros(3, 4);
    assert!(ii.projector(&input(&p, &p.v, &err), &mut P).is_err());
    let bad = ImpactSettings {
        rank_tol: 0.0,
        ..ImpactSettings::default()
    };
    assert!(ImpactInvariant::new(bad, p.capacity()).is_err());
    assert!(Blend::new(0.05, 0.0).is_err());
    assert!(Blend::new(f64::NAN, 0.01).is_err());
}

// ---- blending, Diss. (4.11)

const T: f64 = 0.05;
const TAU: f64 = 0.005;
const T_S: f64 = 0.4;

#[test]
fn alpha_is_continuous_zero_outside_the_window_and_one_at_the_impact() {
    for tau in [TAU, 0.002, 0.02] {
        let b = Blend::new(T, tau).unwrap();
        let act = Activation::Time(b);
        let alpha = |t: f64| act.alpha(&ImpactTiming::at(t, T_S));
        assert_eq!(alpha(T_S), 1.0);
        if tau <= 0.1 * T {
            // about one half at |t − t_s| = T when τ ≪ T
            assert!((alpha(T_S + T) - 0.5).abs() < 0.01);
            assert!((alpha(T_S - T) - 0.5).abs() < 0.01);
        }
        for dt in [1.5 * T, 1.5 * T + 1e-9, 2.0 * T, 10.0] {
            assert_eq!(alpha(T_S + dt), 0.0);
            assert_eq!(alpha(T_S - dt), 0.0);
        }
        assert!(alpha(T_S + 1.5 * T - 1e-6) > 0.0);
        // continuous and monotone on either side: steps of h change α by at most h · max slope,
        // max slope = σ'(0)/τ / (σ_0 − σ_e) ≈ 1/(4τ)
        let h = 1e-6;
        let slope = 0.25 / tau / (1.0 - 2.0 * b.alpha_literal(1.5 * T));
        let (mut t, mut prev) = (T_S - 2.0 * T, 0.0);
        while t < T_S + 2.0 * T {
            t += h;
            let a = alpha(t);
            assert!((0.0..=1.0).contains(&a));
            assert!((a - prev).abs() <= slope * h * 1.001 + 1e-15, "jump at {t}");
            if t < T_S - h {
                assert!(a >= prev);
            } else if t > T_S + h {
                assert!(a <= prev);
            }
            prev = a;
        }
        // close to the literal (4.11) everywhere
        let bound = b.alpha_literal(1.5 * T) + (1.0 - b.alpha_literal(0.0));
        for i in 0..=300 {
            let s = 1.6 * T * i as f64 / 300.0;
            assert!((b.alpha(s) - b.alpha_literal(s)).abs() <= bound + 1e-12);
        }
    }
    // no upcoming impact, undefined time
    let act = ImpactSettings::default().activation;
    assert_eq!(act.alpha(&ImpactTiming::none(T_S)), 0.0);
    assert_eq!(act.alpha(&ImpactTiming::at(f64::NAN, T_S)), 0.0);
}

#[test]
fn distance_activation_is_gated_in_time() {
    let act = Activation::Distance {
        distance: Blend::new(0.02, 0.002).unwrap(),
        gate: Blend::new(0.1, 0.005).unwrap(),
    };
    let at = |t: f64, d: f64| {
        act.alpha(&ImpactTiming {
            t,
            t_impact: Some(T_S),
            distance: Some(d),
        })
    };
    // right after the previous lift-off the foot is near the ground, far from t_s: off
    assert_eq!(at(T_S - 0.3, 0.0), 0.0);
    // inside the gate but high above the ground: off; close to it: on
    assert_eq!(at(T_S - 0.02, 0.1), 0.0);
    assert!(at(T_S - 0.02, 0.0) > 0.99);
    assert!(at(T_S - 0.02, -0.001) > 0.99);
    // early touchdown (before the time-only window of T = 0.05 s would open)
    assert!(at(T_S - 0.09, 0.0) > 0.5);
    // after touchdown the gate ends the window
    assert_eq!(at(T_S + 0.15, 0.0), 0.0);
    // continuous in distance, NaN distance is off, unknown distance leaves the gate
    let mut prev = at(T_S, 0.0);
    for i in 1..=4000 {
        let a = at(T_S, i as f64 * 1e-5);
        assert!((a - prev).abs() < 0.01);
        prev = a;
    }
    assert_eq!(at(T_S, f64::NAN), 0.0);
    let gate_only = act.alpha(&ImpactTiming::at(T_S - 0.09, T_S));
    assert!((gate_only - Blend::new(0.1, 0.005).unwrap().alpha(0.09)).abs() < 1e-15);
}

// ---- modes, Diss. 4.3.1

fn with_mode(p: &Problem, mode: ImpactMode) -> ImpactInvariant {
    let settings = ImpactSettings {
        mode,
        ..ImpactSettings::default()
    };
    ImpactInvariant::new(settings, p.capacity()).unwrap()
}

#[test]
fn modes_default_no_derivative_and_invariant() {
    let p = Problem::new(61, 12, 8, 5, &[0]);
    let err = p.ydot_err(&p.v);
    let inp = input(&p, &p.v, &err);
    let mut full = solver(&p);
    let (proj, _) = project(&mut full, &p, &p.v);
    let A = &p.J_y * p.X();
    let lambda = DVector::from_column_slice(full.lambda());

    let mut default = with_mode(&p, ImpactMode::Default);
    let mut no_d = with_mode(&p, ImpactMode::NoDerivative);
    let mut inv = with_mode(&p, ImpactMode::Invariant);
    for dt in [
        -0.2, -0.076, -0.074, -0.05, -0.01, 0.0, 0.02, 0.05, 0.074, 0.076, 0.3,
    ] {
        let timing = ImpactTiming::at(T_S + dt, T_S);
        let inside = dt.abs() < 1.5 * T;

        // Default: the unprojected error, always
        assert_eq!(
            default.update(&timing, &inp).unwrap(),
            ImpactStatus::Inactive
        );
        assert_eq!(default.ydot_error().into_owned(), err);
        assert_eq!(default.kd_scale(), 1.0);

        // NoDerivative: zero inside the window only
        let s = no_d.update(&timing, &inp).unwrap();
        if inside {
            assert_eq!(s, ImpactStatus::DerivativeOff);
            assert!(no_d.ydot_error().iter().all(|&x| x == 0.0));
            assert_eq!(no_d.kd_scale(), 0.0);
        } else {
            assert_eq!(s, ImpactStatus::Inactive);
            assert_eq!(no_d.ydot_error().into_owned(), err);
            assert_eq!(no_d.kd_scale(), 1.0);
        }

        // Invariant: ẏ̃ − α A λ*, Diss. (4.12)
        let s = inv.update(&timing, &inp).unwrap();
        let alpha = inv.alpha();
        assert_eq!(alpha > 0.0, inside);
        assert_eq!(inv.needs_projection(&timing), inside);
        let want = &err - &A * &lambda * alpha;
        assert!(rel(&inv.ydot_error().into_owned(), &want) < 1e-12);
        assert_eq!(
            s,
            if inside {
                ImpactStatus::Projected
            } else {
                ImpactStatus::Inactive
            }
        );
        if dt == 0.0 {
            assert!(rel(&inv.ydot_error().into_owned(), &proj) < 1e-15);
        }
    }
    // no upcoming impact: every mode passes the error through
    for m in [&mut default, &mut no_d, &mut inv] {
        m.update(&ImpactTiming::none(T_S), &inp).unwrap();
        assert_eq!(m.ydot_error().into_owned(), err);
        assert_eq!(m.v_proj().into_owned(), p.v);
    }
}

#[test]
fn inactive_ticks_accept_empty_jacobians() {
    let p = Problem::new(71, 8, 4, 2, &[]);
    let err = p.ydot_err(&p.v);
    let empty = DMatrix::<f64>::zeros(0, 8);
    let inp = ImpactInput {
        mass: p.M.as_view(),
        j_y: empty.as_view(),
        j_lambda: empty.as_view(),
        j_h: empty.as_view(),
        v: p.v.as_view(),
        ydot_err: err.as_view(),
    };
    let mut ii = solver(&p);
    let timing = ImpactTiming::at(0.0, 1.0);
    assert!(!ii.needs_projection(&timing));
    assert_eq!(ii.update(&timing, &inp).unwrap(), ImpactStatus::Inactive);
    assert_eq!(ii.ydot_error().into_owned(), err);
}

#[test]
fn feedback_law_of_4_10_uses_the_projected_error() {
    let p = Problem::new(81, 10, 6, 3, &[]);
    let err = p.ydot_err(&p.v);
    let mut ii = solver(&p);
    ii.update(&ImpactTiming::at(T_S, T_S), &input(&p, &p.v, &err))
        .unwrap();
    let (ydd_des, y_err) = ([0.5; 6], [0.01, -0.02, 0.0, 0.03, 0.0, -0.01]);
    let (kp, kd) = (
        [40.0, 50.0, 40.0, 150.0, 200.0, 150.0],
        [7.5, 5.0, 5.0, 10.0, 10.0, 5.0],
    );
    let mut cmd = [0.0; 6];
    let e = ii.ydot_error();
    commanded_acceleration(&ydd_des, &y_err, e.as_slice(), &kp, &kd, &mut cmd).unwrap();
    for i in 0..6 {
        let want = ydd_des[i] + kp[i] * y_err[i] + kd[i] * e[i];
        assert!((cmd[i] - want).abs() < 1e-15);
    }
    assert!(commanded_acceleration(&ydd_des, &y_err, &[0.0; 5], &kp, &kd, &mut cmd).is_err());
    let mut out = vec![0.0; 6];
    velocity_error(
        p.J_y.as_view(),
        p.v.as_view(),
        p.ydot_des.as_view(),
        &mut out,
    )
    .unwrap();
    assert!(rel(&DVector::from_vec(out), &err) < 1e-15);
}
