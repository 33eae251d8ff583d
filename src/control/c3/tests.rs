//! Unit tests of C3: Lemke, the projections against enumeration, the QP step against Clarabel,
//! the DARE, and the ADMM on the cartpole with soft walls (c3.md §5).

use super::qp_step::QpStep;
use super::*;
use crate::control::qp::{solve_reference, QpStatus};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_mat(rng: &mut ChaCha8Rng, r: usize, c: usize, s: f64) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.random_range(-s..s))
}

fn rand_vec(rng: &mut ChaCha8Rng, n: usize, s: f64) -> DVector<f64> {
    DVector::from_fn(n, |_, _| rng.random_range(-s..s))
}

/// The cartpole with soft walls from its physical parameters (c3.md §5.1).
pub(crate) fn cartpole() -> (LcsKnot, f64) {
    let (mp, mc, lp, lc, d1, d2, ks, g, dt) =
        (0.411, 0.978, 0.6, 0.4267, 0.35, -0.35, 100.0, 9.81, 0.01);
    let ac = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            g * mp / mc,
            0.0,
            0.0,
            0.0,
            g * (mc + mp) / (lc * mc),
            0.0,
            0.0,
        ],
    );
    let bc = DMatrix::from_column_slice(4, 1, &[0.0, 0.0, 1.0 / mc, 1.0 / (lc * mc)]);
    let a = -1.0 / mc + lp / (mc * lc);
    let b = -1.0 / (mc * lc) + lp * (mc + mp) / (mc * mp * lc * lc);
    let dc = DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, a, -a, b, -b]);
    let knot = LcsKnot {
        A: DMatrix::identity(4, 4) + ac * dt,
        B: bc * dt,
        D: dc * dt,
        d: DVector::zeros(4),
        E: DMatrix::from_row_slice(2, 4, &[-1.0, lp, 0.0, 0.0, 1.0, -lp, 0.0, 0.0]),
        F: DMatrix::identity(2, 2) / ks,
        H: DMatrix::zeros(2, 1),
        c: DVector::from_vec(vec![d1, -d2]),
    };
    (knot, dt)
}

fn cartpole_x0() -> DVector<f64> {
    DVector::from_vec(vec![0.1, -0.5, 0.5, -0.4])
}

/// The reference test's C3 setup (c3.md §5.1): N = 5, Q = diag(10, 2, 1, 1), Q_N = DARE,
/// R = 1, G = 0.1 on x and λ, U = 1000 on x, 1 on λ, 10 ADMM iterations, ρ = 2.
pub(crate) fn cartpole_c3(projection: Projection) -> C3 {
    cartpole_c3_with(projection, |_| {})
}

/// [`cartpole_c3`] with options changed by `f`.
pub(crate) fn cartpole_c3_with(projection: Projection, f: impl FnOnce(&mut C3Options)) -> C3 {
    let (knot, dt) = cartpole();
    let q = DMatrix::from_diagonal(&DVector::from_vec(vec![10.0, 2.0, 1.0, 1.0]));
    let r = DMatrix::identity(1, 1);
    let qn = dare(&knot.A, &knot.B, &q, &r).unwrap();
    let lcs = Lcs::time_invariant(knot, 5, dt).unwrap();
    let (g, u) = if projection == Projection::C3Plus {
        (
            DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0]),
            DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1e4, 1e4]),
        )
    } else {
        (
            DVector::from_vec(vec![0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.0]),
            DVector::from_vec(vec![1000.0, 1000.0, 1000.0, 1000.0, 1.0, 1.0, 0.0]),
        )
    };
    let costs = C3Costs::uniform(q, qn, r, g, u, DVector::zeros(4), 5);
    let mut opts = C3Options {
        admm_iterations: 10,
        rho_scale: 2.0,
        end_on_qp_step: true,
        delta_x0: false,
        warm_start: false,
        projection,
        penalize_input_change: false,
        scale_lcs: false,
        ..C3Options::default()
    };
    f(&mut opts);
    C3::new(lcs, costs, opts).unwrap()
}

const PROJECTIONS: [Projection; 3] = [
    Projection::Miqp { big_m: 1000.0 },
    Projection::C3Plus,
    Projection::Qp { alpha: 0.01 },
];

#[test]
fn lemke_solves_random_p_matrix_lcps() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for trial in 0..300 {
        let n = 1 + trial % 9;
        // Positive definite (not symmetric) => P-matrix: S PD plus a skew part.
        let a = rand_mat(&mut rng, n, n, 1.0);
        let k = rand_mat(&mut rng, n, n, 2.0);
        let m = &a * a.transpose() + DMatrix::identity(n, n) * 0.05 + (&k - k.transpose());
        let q = rand_vec(&mut rng, n, 3.0);
        let z = lemke(&m, &q).unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        let w = &m * &z + &q;
        let s = q.amax().max(1.0) * 1e-9;
        assert!(z.iter().all(|&v| v >= 0.0), "trial {trial}: z {z}");
        assert!(w.iter().all(|&v| v >= -s), "trial {trial}: w {w}");
        for i in 0..n {
            assert!(
                z[i].min(w[i]).abs() <= s,
                "trial {trial}: pair {i} z {z} w {w}"
            );
        }
    }
}

#[test]
fn lemke_degenerate_and_trivial_cases() {
    // q ≥ 0: z = 0.
    let m = DMatrix::identity(3, 3);
    assert_eq!(
        lemke(&m, &DVector::from_vec(vec![1.0, 0.0, 2.0])).unwrap(),
        DVector::zeros(3)
    );
    // Ties in the first ratio test (equal negative q) with a P-matrix.
    let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0]);
    let z = lemke(&m, &DVector::from_vec(vec![-1.0, -1.0])).unwrap();
    assert!((z[0] - 1.0 / 3.0).abs() < 1e-12 && (z[1] - 1.0 / 3.0).abs() < 1e-12);
    // No solution: w = −z − 1 ≥ 0 impossible with z ≥ 0.
    let m = DMatrix::from_element(1, 1, -1.0);
    assert!(matches!(
        lemke(&m, &DVector::from_element(1, -1.0)),
        Err(LemkeError::Ray { .. })
    ));
    assert!(matches!(
        lemke(&DMatrix::zeros(2, 3), &DVector::zeros(2)),
        Err(LemkeError::Dimension { .. })
    ));
}

#[test]
fn cartpole_simulation_starts_in_the_right_wall() {
    // c3.md §5.3 test 1: from x0 with u = 0, λ = [5, 0] and x⁺ = A x0 + D λ.
    let (knot, dt) = cartpole();
    let lcs = Lcs::time_invariant(knot.clone(), 5, dt).unwrap();
    let x0 = cartpole_x0();
    let (x1, lambda) = lcs.simulate(&x0, &DVector::zeros(1)).unwrap();
    assert!(
        (lambda[0] - 5.0).abs() < 1e-12 && lambda[1] == 0.0,
        "{lambda}"
    );
    let expect = &knot.A * &x0 + &knot.D * &lambda;
    assert!((x1 - expect).amax() < 1e-15);
    // The numbers of c3.md §5.1.
    assert!((knot.A[(3, 1)] - 0.3265199757).abs() < 1e-9);
    assert!((knot.D[(3, 0)] - 0.0899119237).abs() < 1e-9);
    let (_, s) = lcs.scaled();
    assert!((s - 15.9238).abs() < 1e-3, "scale {s}");
}

#[test]
fn lcs_rejects_wrong_shapes() {
    let (mut knot, dt) = cartpole();
    knot.E = DMatrix::zeros(2, 3);
    let e = Lcs::time_invariant(knot, 5, dt).unwrap_err();
    assert!(
        e.to_string().contains("E (knot 0) is 2×3, expected 2×4"),
        "{e}"
    );
}

#[test]
fn dare_matches_the_reference_terminal_cost() {
    let (knot, _) = cartpole();
    let q = DMatrix::from_diagonal(&DVector::from_vec(vec![10.0, 2.0, 1.0, 1.0]));
    let p = dare(&knot.A, &knot.B, &q, &DMatrix::identity(1, 1)).unwrap();
    // scipy solve_discrete_are values quoted in c3.md §5.1.
    let expect = [
        [
            1379.7129527758,
            -2516.7973935171,
            894.9053512648,
            -523.1586723640,
        ],
        [
            -2516.7973935171,
            15852.4561550727,
            -2924.1313170481,
            3037.8722792292,
        ],
        [
            894.9053512648,
            -2924.1313170481,
            969.2091806446,
            -607.1055026753,
        ],
        [
            -523.1586723640,
            3037.8722792292,
            -607.1055026753,
            596.7803756649,
        ],
    ];
    for r in 0..4 {
        for c in 0..4 {
            let e = expect[r][c];
            assert!(
                (p[(r, c)] - e).abs() <= 1e-6 * e.abs(),
                "({r},{c}) {} vs {e}",
                p[(r, c)]
            );
        }
    }
}

fn random_knot(rng: &mut ChaCha8Rng, n: usize, m: usize, k: usize) -> LcsKnot {
    let f = rand_mat(rng, m, m, 1.0);
    LcsKnot {
        A: rand_mat(rng, n, n, 1.0),
        B: rand_mat(rng, n, k, 1.0),
        D: rand_mat(rng, n, m, 1.0),
        d: rand_vec(rng, n, 1.0),
        E: rand_mat(rng, m, n, 1.0),
        // Not necessarily PSD: the MIQP does not need it.
        F: &f * f.transpose() * 0.5 + rand_mat(rng, m, m, 0.3),
        H: rand_mat(rng, m, k, 1.0),
        c: rand_vec(rng, m, 1.0),
    }
}

#[test]
fn miqp_branch_and_bound_equals_enumeration() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut p = KnotProjector::new(true);
    let mut pruned = 0;
    for trial in 0..150 {
        let (n, m, k) = (3, 1 + trial % 5, 1 + trial % 2);
        let knot = random_knot(&mut rng, n, m, k);
        let nz = n + m + k;
        let w: Vec<f64> = (0..nz).map(|_| rng.random_range(0.1..10.0)).collect();
        let zw = rand_vec(&mut rng, nz, 2.0);
        let big_m = if trial % 3 == 0 { 3.0 } else { 1000.0 };
        let brute = project_miqp_enumerate(&knot, &w, &zw, big_m);
        let bnb = p.project_miqp(&knot, &w, &zw, big_m, None);
        match (brute, bnb) {
            (Ok(b), Ok(r)) => {
                assert!(
                    (b.objective - r.objective).abs() <= 1e-7 * b.objective.max(1e-3),
                    "trial {trial}: enumeration {} vs branch-and-bound {}",
                    b.objective,
                    r.objective
                );
                // The result is complementary and within the big-M bounds.
                let (x, l, u) = (
                    r.delta.rows(0, n).into_owned(),
                    r.delta.rows(n, m).into_owned(),
                    r.delta.rows(n + m, k).into_owned(),
                );
                let gap = knot.gap(&x, &l, &u);
                for j in 0..m {
                    assert!(l[j] >= -1e-9 && gap[j] >= -1e-9, "trial {trial}");
                    assert!(l[j].min(gap[j]) <= 1e-8, "trial {trial}: λ {l} gap {gap}");
                    assert!(l[j] <= big_m + 1e-9 && gap[j] <= big_m + 1e-9);
                }
                if r.nodes < (1 << m) {
                    pruned += 1;
                }
                // Warm-started from the optimal mode: same optimum.
                let warm = p
                    .project_miqp(&knot, &w, &zw, big_m, Some(&r.mode))
                    .unwrap();
                assert!((warm.objective - r.objective).abs() <= 1e-7 * r.objective.max(1e-3));
            }
            (Err(_), Err(_)) => {}
            (b, r) => panic!("trial {trial}: enumeration {b:?} vs branch-and-bound {r:?}"),
        }
    }
    assert!(pruned > 30, "branch-and-bound never pruned ({pruned})");
}

#[test]
fn c3plus_closed_form_equals_the_exact_projection() {
    // The C3+ projection is the MIQP projection of (λ, η) with gap = η: a knot whose "state"
    // is η (E = I, F = 0, H = 0, c = 0) and weights a on λ, b on η.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut p = KnotProjector::new(false);
    for trial in 0..200 {
        let m = 1 + trial % 4;
        let knot = LcsKnot {
            A: DMatrix::identity(m, m),
            B: DMatrix::zeros(m, 0),
            D: DMatrix::zeros(m, m),
            d: DVector::zeros(m),
            E: DMatrix::identity(m, m),
            F: DMatrix::zeros(m, m),
            H: DMatrix::zeros(m, 0),
            c: DVector::zeros(m),
        };
        let a: Vec<f64> = (0..m).map(|_| rng.random_range(0.01..100.0)).collect();
        let b: Vec<f64> = (0..m).map(|_| rng.random_range(0.01..100.0)).collect();
        let eta = rand_vec(&mut rng, m, 3.0);
        let lam = rand_vec(&mut rng, m, 3.0);
        // MIQP variables [η (as x); λ].
        let mut zw_miqp = DVector::zeros(2 * m);
        zw_miqp.rows_mut(0, m).copy_from(&eta);
        zw_miqp.rows_mut(m, m).copy_from(&lam);
        let w: Vec<f64> = b.iter().chain(a.iter()).copied().collect();
        let exact = p.project_miqp(&knot, &w, &zw_miqp, 1000.0, None).unwrap();
        // C3+ layout [x (none); λ; u (none); η].
        let mut zw = DVector::zeros(2 * m);
        zw.rows_mut(0, m).copy_from(&lam);
        zw.rows_mut(m, m).copy_from(&eta);
        let d = project_c3plus(&zw, 0, m, 0, &a, &b);
        let obj: f64 = (0..m)
            .map(|j| a[j] * (d[j] - lam[j]).powi(2) + b[j] * (d[m + j] - eta[j]).powi(2))
            .sum();
        assert!(
            (obj - exact.objective).abs() <= 1e-8 * exact.objective.max(1e-6),
            "trial {trial}: C3+ {obj} vs exact {}",
            exact.objective
        );
        for j in 0..m {
            assert!(d[j] >= 0.0 && d[m + j] >= 0.0 && d[j] * d[m + j] == 0.0);
            assert!((d[j] - exact.delta[m + j]).abs() < 1e-6, "trial {trial}");
            assert!((d[m + j] - exact.delta[j]).abs() < 1e-6, "trial {trial}");
        }
    }
}

#[test]
fn qp_projection_is_feasible_and_fixes_feasible_points() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut p = KnotProjector::new(true);
    for trial in 0..100 {
        let (n, m, k) = (3, 1 + trial % 4, 1);
        let mut knot = random_knot(&mut rng, n, m, k);
        let f = rand_mat(&mut rng, m, m, 1.0);
        knot.F = &f * f.transpose() + DMatrix::identity(m, m) * 0.1;
        let nz = n + m + k;
        let w: Vec<f64> = (0..nz).map(|_| rng.random_range(0.1..10.0)).collect();
        let zw = rand_vec(&mut rng, nz, 2.0);
        let d = p.project_qp(&knot, &w, &zw, 0.01).unwrap();
        let gap = knot.gap(
            &d.rows(0, n).into_owned(),
            &d.rows(n, m).into_owned(),
            &d.rows(n + m, k).into_owned(),
        );
        for j in 0..m {
            assert!(d[n + j] >= -1e-9 && gap[j] >= -1e-9, "trial {trial}");
        }
        // With α = 1 the objective is a weighted distance, so a feasible point is its own
        // projection.
        let mut feas = zw.clone();
        for j in 0..m {
            feas[n + j] = zw[n + j].abs();
        }
        let g = knot.gap(
            &feas.rows(0, n).into_owned(),
            &feas.rows(n, m).into_owned(),
            &feas.rows(n + m, k).into_owned(),
        );
        if g.iter().all(|&v| v > 0.0) {
            let d = p.project_qp(&knot, &w, &feas, 1.0).unwrap();
            assert!((d - &feas).amax() < 1e-6, "trial {trial}");
        }
    }
}

#[test]
fn qp_step_matches_clarabel() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for projection in PROJECTIONS {
        let c3 = cartpole_c3_with(projection, |o| {
            o.u_min = Some(DVector::from_element(1, -2.0));
            o.u_max = Some(DVector::from_element(1, 2.0));
            o.x_min = Some(DVector::from_element(4, -0.55));
            o.x_max = Some(DVector::from_element(4, 0.6));
        });
        let mut step = QpStep::new(&c3.lcs, &c3.options);
        let x0 = cartpole_x0();
        let lambda0 = DVector::from_vec(vec![5.0, 0.0]);
        step.setup(&c3.lcs, &c3.costs, &c3.options, &x0, Some(&lambda0), None);
        let nz = step.nz;
        let g = c3.costs.g.clone() * 3.0;
        let t: Vec<DVector<f64>> = (0..5).map(|_| rand_vec(&mut rng, nz, 1.0)).collect();
        let out = step.solve(0, &g, &t).unwrap();
        assert_eq!(step.fallbacks, 0, "the Riccati step solved it");
        step.ensure_dense();
        let dense = step.solve_dense(0, &g, &t).unwrap();
        let reference = solve_reference(&step.qp);
        for i in 0..5 {
            assert!(
                (&dense.z[i] - &out.z[i]).amax() < 1e-6,
                "{projection:?} dense knot {i}"
            );
        }
        assert_eq!(reference.status, QpStatus::Solved);
        for i in 0..5 {
            let r = reference.x.rows(i * nz, nz);
            assert!((&out.z[i] - r).amax() < 1e-6, "{projection:?} knot {i}");
        }
        // The dynamics hold and λ₀ is pinned.
        let kn = c3.lcs.knot(0);
        for i in 0..4 {
            let (x, l, u) = (
                out.z[i].rows(0, 4).into_owned(),
                out.z[i].rows(4, 2).into_owned(),
                out.z[i].rows(6, 1).into_owned(),
            );
            let next = kn.next(&x, &l, &u);
            assert!((next - out.z[i + 1].rows(0, 4)).amax() < 1e-9);
        }
        assert!((out.z[0].rows(4, 2) - &lambda0).amax() < 1e-12);
        assert!((out.z[0].rows(0, 4) - &x0).amax() < 1e-12);
    }
}

#[test]
fn one_solve_from_x0_is_consistent() {
    // c3.md §5.3 test 3 for every projection.
    for projection in PROJECTIONS {
        let mut c3 = cartpole_c3(projection);
        let x0 = cartpole_x0();
        let plan = c3.solve(&x0).unwrap().clone();
        assert!(!plan.fallback, "{projection:?}: {:?}", c3.stats().failure);
        assert!((plan.z[0].rows(0, 4) - &x0).amax() < 1e-10);
        assert!((&plan.lambda[0] - DVector::from_vec(vec![5.0, 0.0])).amax() < 1e-9);
        let kn = c3.lcs.knot(0);
        for i in 0..5 {
            let r = kn.next(&plan.x[i], &plan.lambda[i], &plan.u[i]) - &plan.x[i + 1];
            assert!(r.amax() < 1e-8, "{projection:?}: dynamics residual {r}");
        }
        let u0 = plan.first_input(4, 2, 1)[0];
        assert!(u0.is_finite() && u0.abs() > 1e-3, "{projection:?}: u0 {u0}");
        assert_eq!(c3.stats().admm_iterations, 10);
    }
}

#[test]
fn admm_converges_to_a_complementary_plan() {
    // Many iterations: z and δ agree and the final QP's plan satisfies complementarity.
    let mut c3 = cartpole_c3_with(Projection::Miqp { big_m: 1000.0 }, |o| {
        o.admm_iterations = 30;
        o.rho_scale = 1.6;
    });
    // Just off the right wall (gap 0.02) and moving into it: contact within the horizon.
    let x0 = DVector::from_vec(vec![0.33, 0.0, 1.0, 0.0]);
    let plan = c3.solve(&x0).unwrap().clone();
    assert!(!plan.fallback);
    let residual = c3.stats().consensus_residual;
    let mut few = cartpole_c3_with(Projection::Miqp { big_m: 1000.0 }, |o| {
        o.admm_iterations = 5;
        o.rho_scale = 1.6;
    });
    few.solve(&x0).unwrap();
    let early = few.stats().consensus_residual;
    assert!(
        residual < 1e-2 && residual < 0.1 * early,
        "consensus residual {residual} after 30 iterations, {early} after 5"
    );
    let kn = c3.lcs.knot(0);
    let mut worst: f64 = 0.0;
    let mut active = 0;
    for i in 0..5 {
        let gap = kn.gap(&plan.x[i], &plan.lambda[i], &plan.u[i]);
        for j in 0..2 {
            let l = plan.lambda[i][j];
            worst = worst.max((-l).max(-gap[j]).max(l.min(gap[j])));
            if i > 0 && l > 1e-3 {
                active += 1;
            }
        }
    }
    // λ is in N (up to ~2 here), the gap in m: 1e-3 is a 0.05 % violation of the force.
    assert!(worst < 1e-3, "complementarity violation {worst}");
    assert!(
        active > 0,
        "the plan should use the wall after knot 0: {:?}",
        plan.lambda
    );
}

#[test]
fn parallel_and_warm_start_do_not_change_the_exact_plan() {
    let x0 = cartpole_x0();
    let run = |parallel: bool, warm: bool| {
        let mut c3 = cartpole_c3_with(Projection::Miqp { big_m: 1000.0 }, |o| {
            o.parallel = parallel;
            o.warm_start = warm;
        });
        let (knot, _) = cartpole();
        let lcs = Lcs::time_invariant(knot, 5, 0.01).unwrap();
        let mut x = x0.clone();
        let mut plans = Vec::new();
        for _ in 0..20 {
            let plan = c3.solve(&x).unwrap().clone();
            let u = plan.first_input(4, 2, 1);
            x = lcs.simulate(&x, &u).unwrap().0;
            plans.push(plan);
        }
        plans
    };
    let base = run(false, false);
    let par = run(true, false);
    assert_eq!(
        base, par,
        "parallel projection must give bit-identical plans"
    );
    let warm = run(true, true);
    for (a, b) in base.iter().zip(&warm) {
        for (za, zb) in a.z.iter().zip(&b.z) {
            assert!((za - zb).amax() < 1e-6, "warm start changed the plan");
        }
    }
}

#[test]
fn infeasible_bounds_give_the_fallback_plan() {
    let mut c3 = cartpole_c3_with(Projection::C3Plus, |o| {
        o.x_min = Some(DVector::from_element(4, 100.0));
        o.x_max = Some(DVector::from_element(4, 200.0));
    });
    let x0 = cartpole_x0();
    let plan = c3.solve(&x0).unwrap().clone();
    assert!(plan.fallback && c3.stats().failure.is_some());
    for i in 0..5 {
        assert_eq!(plan.z[i].rows(0, 4), x0.rows(0, 4));
        assert!(plan.u[i].iter().all(|&v| v == 0.0));
    }
}

#[test]
fn options_and_costs_are_checked() {
    let (knot, dt) = cartpole();
    let lcs = Lcs::time_invariant(knot, 5, dt).unwrap();
    let q = DMatrix::identity(4, 4);
    let costs = C3Costs::uniform(
        q.clone(),
        q,
        DMatrix::identity(1, 1),
        DVector::zeros(6),
        DVector::zeros(7),
        DVector::zeros(4),
        5,
    );
    let e = C3::new(lcs.clone(), costs, C3Options::default()).unwrap_err();
    assert!(e.to_string().contains("G diagonal length"), "{e}");
    let opts = C3Options {
        rho_scale: 0.0,
        ..C3Options::default()
    };
    let costs = cartpole_c3(Projection::C3Plus).costs.clone();
    assert!(C3::new(lcs, costs, opts).is_err());
}

#[test]
fn shifted_warm_starts_with_active_input_bounds_give_the_cold_plans() {
    // Tight input bounds are active at the start; each QP sub-problem's active set is carried
    // to the next solve shifted by one knot. Warm and cold solves must give the same plans
    // (the warm set is only a starting guess), with and without the input-change penalty.
    // With λ ≥ 0 the QP steps' primal-dual active sets are carried over as well.
    for projection in [Projection::C3Plus, Projection::Qp { alpha: 0.01 }] {
        for (penalize, nonnegative) in [(false, false), (true, false), (false, true)] {
            let run = |warm: bool| {
                let mut c3 = cartpole_c3_with(projection, |o| {
                    o.warm_start = warm;
                    o.penalize_input_change = penalize;
                    o.lambda_nonnegative = nonnegative;
                    o.u_min = Some(DVector::from_element(1, -4.0));
                    o.u_max = Some(DVector::from_element(1, 4.0));
                });
                let (knot, _) = cartpole();
                let lcs = Lcs::time_invariant(knot, 5, 0.01).unwrap();
                let mut x = cartpole_x0();
                let mut out = Vec::new();
                for _ in 0..40 {
                    let plan = c3.solve(&x).unwrap().clone();
                    assert!(!plan.fallback, "{:?}", c3.stats().failure);
                    let u = plan.first_input(4, 2, 1);
                    assert!(u[0].abs() <= 4.0 + 1e-9);
                    x = lcs.simulate(&x, &u).unwrap().0;
                    out.push(plan);
                }
                out
            };
            let (cold, warm) = (run(false), run(true));
            let saturated = cold
                .iter()
                .filter(|p| (p.u[0][0].abs() - 4.0).abs() < 1e-9)
                .count();
            assert!(saturated > 0, "{projection:?}: the bound is never active");
            for (k, (a, b)) in cold.iter().zip(&warm).enumerate() {
                for (za, zb) in a.z.iter().zip(&b.z) {
                    assert!(
                        (za - zb).amax() < 1e-7,
                        "{projection:?} penalize {penalize}, solve {k}: warm {zb} vs cold {za}"
                    );
                }
            }
        }
    }
}

/// A random LCS with a positive definite F (a P-matrix LCP per knot): 2-6 states, forces in
/// `m_range`, 1-3 inputs, 1-5 knots; and the projection to test it with (C3+ or the exact
/// MIQP, alternating with `trial`).
fn random_lcs(
    rng: &mut ChaCha8Rng,
    m_range: std::ops::Range<usize>,
    trial: usize,
) -> (Lcs, Projection) {
    let (n, m, k, nn) = (
        rng.random_range(2..7),
        rng.random_range(m_range),
        rng.random_range(1..4),
        rng.random_range(1..6),
    );
    let knots: Vec<LcsKnot> = (0..nn)
        .map(|_| LcsKnot {
            A: DMatrix::identity(n, n) + rand_mat(rng, n, n, 0.3),
            B: rand_mat(rng, n, k, 1.0),
            D: rand_mat(rng, n, m, 1.0),
            d: rand_vec(rng, n, 0.2),
            E: rand_mat(rng, m, n, 1.0),
            F: {
                let f = rand_mat(rng, m, m, 1.0);
                &f * f.transpose() + DMatrix::identity(m, m) * 0.1
            },
            H: rand_mat(rng, m, k, 1.0),
            c: rand_vec(rng, m, 1.0),
        })
        .collect();
    let projection = [Projection::C3Plus, Projection::Miqp { big_m: 1000.0 }][trial % 2];
    (Lcs::new(knots, 0.1).unwrap(), projection)
}

/// Random costs for `lcs` and `projection`: diagonal Q and R, G with entries in [g_min, 2), U = I
/// and random targets (z has the gap copy η with C3+).
fn random_costs(rng: &mut ChaCha8Rng, lcs: &Lcs, projection: Projection, g_min: f64) -> C3Costs {
    let ((n, m, k), nn) = (lcs.dims(), lcs.horizon());
    let nz = n
        + m
        + k
        + if projection == Projection::C3Plus {
            m
        } else {
            0
        };
    C3Costs {
        q: (0..=nn).map(|_| rand_diag(rng, n)).collect(),
        r: (0..nn).map(|_| rand_diag(rng, k)).collect(),
        g: DVector::from_fn(nz, |_, _| rng.random_range(g_min..2.0)),
        u: DVector::from_element(nz, 1.0),
        x_des: (0..=nn).map(|_| rand_vec(rng, n, 1.0)).collect(),
    }
}

/// A random positive diagonal weight matrix (entries in [0.1, 3)).
fn rand_diag(rng: &mut ChaCha8Rng, len: usize) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_fn(len, |_, _| rng.random_range(0.1..3.0)))
}

/// A random LCS QP step (n, m, k) with bounds, solved by the Riccati step and by Clarabel on
/// the dense assembly of the same problem: the largest difference, and whether a primal-dual
/// active-set solve (λ ≥ 0) was finished by the dual active set.
fn riccati_vs_clarabel(
    c3: &C3,
    x0: &DVector<f64>,
    lambda0: Option<&DVector<f64>>,
    u_prev: Option<&[DVector<f64>]>,
    g: &DVector<f64>,
    t: &[DVector<f64>],
) -> Option<(f64, bool)> {
    let mut step = QpStep::new(&c3.lcs, &c3.options);
    step.setup(&c3.lcs, &c3.costs, &c3.options, x0, lambda0, u_prev);
    let out = step.solve(0, g, t);
    assert_eq!(step.fallbacks, 0);
    step.ensure_dense();
    let Ok(out) = out else {
        // Infeasible bounds: the dense solver and Clarabel agree.
        assert!(step.solve_dense(0, g, t).is_err());
        assert_ne!(solve_reference(&step.qp).status, QpStatus::Solved);
        return None;
    };
    // (The dense solve fills P and q of the assembled problem.)
    let dense = step.solve_dense(0, g, t).unwrap();
    let reference = solve_reference(&step.qp);
    assert_eq!(reference.status, QpStatus::Solved);
    let nz = step.nz;
    for (a, b) in dense.z.iter().zip(&out.z) {
        assert!(
            (a - b).amax() < 1e-6,
            "Riccati vs dense: {}",
            (a - b).amax()
        );
    }
    let mut y = DVector::zeros(step.qp.n());
    for (i, z) in out.z.iter().enumerate() {
        y.rows_mut(i * nz, nz).copy_from(z);
    }
    let nn = out.z.len();
    y.rows_mut(nn * nz, x0.len()).copy_from(&out.x_n);
    // Feasible for the dense problem, and the same optimum.
    assert!(
        step.qp.max_violation(&y, 1e20) < 1e-7,
        "{}",
        step.qp.max_violation(&y, 1e20)
    );
    if c3.options.lambda_nonnegative {
        let (n, m, _) = c3.lcs.dims();
        for z in &out.z {
            assert!(
                z.rows(n, m).min() >= -1e-9,
                "λ ≥ 0 bound: {}",
                z.rows(n, m).min()
            );
        }
    }
    let (fr, fc) = (step.qp.objective(&y), step.qp.objective(&reference.x));
    assert!(fr <= fc + 1e-7 * fc.abs().max(1.0), "{fr} vs {fc}");
    Some(((&y - &reference.x).amax(), step.pdas_fallbacks() > 0))
}

#[test]
fn riccati_qp_step_matches_clarabel_on_random_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut active_seen, mut solved, mut infeasible) = (0, 0, 0);
    for trial in 0..40 {
        let (lcs, projection) = random_lcs(&mut rng, 1..6, trial);
        let ((n, m, k), nn) = (lcs.dims(), lcs.horizon());
        let costs = random_costs(&mut rng, &lcs, projection, 0.0);
        let nz = costs.g.len();
        let opts = C3Options {
            projection,
            scale_lcs: false,
            u_min: Some(DVector::from_element(k, -0.3)),
            u_max: Some(DVector::from_element(k, 0.4)),
            x_min: Some(DVector::from_fn(n, |i, _| {
                if i % 2 == 0 {
                    -0.5
                } else {
                    f64::NEG_INFINITY
                }
            })),
            x_max: Some(DVector::from_element(n, 0.6)),
            lambda_nonnegative: trial % 4 == 1,
            ..C3Options::default()
        };
        let c3 = C3::new(lcs, costs, opts).unwrap();
        let x0 = rand_vec(&mut rng, n, 0.5);
        let g = c3.costs.g.clone() * 2.0;
        let t: Vec<DVector<f64>> = (0..nn).map(|_| rand_vec(&mut rng, nz, 1.0)).collect();
        let u_prev: Vec<DVector<f64>> = (0..nn).map(|_| rand_vec(&mut rng, k, 0.3)).collect();
        let lambda0 = (trial % 3 == 0).then(|| rand_vec(&mut rng, m, 1.0).abs());
        // Count problems where bounds bind (the unconstrained optimum violates them).
        let free = C3::new(
            c3.lcs.clone(),
            c3.costs.clone(),
            C3Options {
                u_min: None,
                u_max: None,
                x_min: None,
                x_max: None,
                ..c3.options.clone()
            },
        )
        .unwrap();
        let mut fs = QpStep::new(&free.lcs, &free.options);
        fs.setup(
            &free.lcs,
            &free.costs,
            &free.options,
            &x0,
            lambda0.as_ref(),
            Some(&u_prev),
        );
        let fo = fs.solve(0, &g, &t).unwrap();
        let binding =
            fo.z.iter()
                .any(|z| z.rows(n + m, k).iter().any(|&u| !(-0.3..=0.4).contains(&u)));
        match riccati_vs_clarabel(&c3, &x0, lambda0.as_ref(), Some(&u_prev), &g, &t) {
            Some((diff, _)) => {
                solved += 1;
                active_seen += usize::from(binding);
                assert!(diff < 1e-6, "trial {trial}: {diff}");
            }
            None => infeasible += 1,
        }
    }
    eprintln!("{solved} solved ({active_seen} with active bounds), {infeasible} infeasible");
    assert!(
        solved >= 20 && active_seen >= 10,
        "{solved} solved, {active_seen} active"
    );
}

#[test]
fn riccati_qp_step_matches_clarabel_on_the_tray_lcs() {
    // The tray LCS of Diss. 5.4.1 (19 states, 28 forces, 3 inputs, N = 5) at the resting
    // configuration with the end effector under the tray, Table 5.3-like weights, input and
    // workspace bounds, random consensus targets.
    use super::tray::NX;
    let model = super::tray_tests::model();
    let mut x = DVector::zeros(NX);
    x.rows_mut(0, 3).copy_from_slice(&[0.65, 0.0, 0.474]);
    x[3] = 1.0;
    x.rows_mut(7, 3).copy_from_slice(&[0.65, 0.0, 0.490]);
    let lcs = model.lcs(&x, 5, 0.075).unwrap();
    let (n, m, k) = lcs.dims();
    assert_eq!((n, m, k), (19, 28, 3));
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let cases = [Projection::C3Plus, Projection::Miqp { big_m: 1000.0 }]
        .into_iter()
        .flat_map(|p| [(p, false), (p, true)]);
    for (projection, lambda_nonnegative) in cases {
        let qd: Vec<f64> = [
            150.0, 150.0, 150.0, 0.0, 1.0, 1.0, 0.0, 15000.0, 15000.0, 15000.0,
        ]
        .into_iter()
        .chain([5.0, 5.0, 15.0, 10.0, 10.0, 1.0, 5.0, 5.0, 5.0])
        .map(|v| 50.0 * v)
        .collect();
        let q = DMatrix::from_diagonal(&DVector::from_vec(qd));
        let r = DMatrix::from_diagonal(&DVector::from_vec(vec![7.5, 7.5, 5.0]));
        let nz = n
            + m
            + k
            + if projection == Projection::C3Plus {
                m
            } else {
                0
            };
        let g = DVector::from_fn(nz, |i, _| {
            if i < n {
                0.1
            } else if i < n + m {
                10.0
            } else if i < n + m + k {
                0.1
            } else {
                10.0
            }
        });
        let mut xd = x.clone();
        xd[0] = 0.45;
        xd[7] = 0.45;
        let costs = C3Costs::uniform(q.clone(), q, r, g.clone(), g.clone(), xd, 5);
        let mut lo = DVector::from_element(n, f64::NEG_INFINITY);
        let mut hi = DVector::from_element(n, f64::INFINITY);
        lo.rows_mut(0, 3).copy_from_slice(&[0.4, -0.1, 0.35]);
        hi.rows_mut(0, 3).copy_from_slice(&[0.6, 0.1, 0.7]);
        let opts = C3Options {
            projection,
            u_min: Some(DVector::from_vec(vec![-10.0, -10.0, 0.0])),
            u_max: Some(DVector::from_vec(vec![10.0, 10.0, 30.0])),
            x_min: Some(lo),
            x_max: Some(hi),
            lambda_nonnegative,
            ..C3Options::default()
        };
        let c3 = C3::new(lcs.clone(), costs, opts).unwrap();
        for scale in [1.0, 4.0, 16.0] {
            let t: Vec<DVector<f64>> = (0..5)
                .map(|_| {
                    let mut v = rand_vec(&mut rng, nz, 0.5);
                    v.rows_mut(0, n).copy_from(&x);
                    v
                })
                .collect();
            let (diff, fell_back) =
                riccati_vs_clarabel(&c3, &x, None, None, &(&g * scale), &t).expect("feasible");
            // With many λ bounds active (a degenerate optimum) Clarabel's interior point stops
            // about 1e-5 from the vertex; the exact dense solver agrees with the Riccati step to
            // 1e-6 inside riccati_vs_clarabel either way.
            let tol = if lambda_nonnegative { 1e-4 } else { 1e-6 };
            assert!(
                diff < tol,
                "{projection:?} λ≥0 {lambda_nonnegative} ×{scale}: {diff}"
            );
            // With λ ≥ 0 the primal-dual active set solves the tray's problems by itself.
            assert!(
                !fell_back,
                "{projection:?} ×{scale}: the dual active set finished"
            );
        }
    }
}

#[test]
fn nonnegative_force_qp_steps_match_clarabel_and_rarely_need_the_dual_active_set() {
    // λ ≥ 0 bounds every force of every knot, so many bounds bind at once: the case the
    // primal-dual active set (riccati/pdas.rs) is for. It must give Clarabel's optimum, with
    // and without state bounds and a pinned λ₀, and converge by itself on nearly all problems
    // (a non-converged solve is finished by the dual active set, which the comparison covers).
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut solved, mut fell_back, mut held) = (0, 0, 0);
    for trial in 0..120 {
        let (lcs, projection) = random_lcs(&mut rng, 2..8, trial);
        let ((n, m, k), nn) = (lcs.dims(), lcs.horizon());
        let costs = random_costs(&mut rng, &lcs, projection, 0.1);
        let nz = costs.g.len();
        let state_bounds = trial % 3 != 0;
        let opts = C3Options {
            projection,
            scale_lcs: false,
            u_min: Some(DVector::from_element(k, -0.3)),
            u_max: Some(DVector::from_element(k, 0.4)),
            x_min: state_bounds.then(|| DVector::from_element(n, -0.5)),
            x_max: state_bounds.then(|| DVector::from_element(n, 0.6)),
            lambda_nonnegative: true,
            ..C3Options::default()
        };
        let c3 = C3::new(lcs, costs, opts).unwrap();
        let x0 = rand_vec(&mut rng, n, 0.5);
        let g = c3.costs.g.clone() * 2.0;
        // Targets pulling the forces negative make the λ bounds bind.
        let t: Vec<DVector<f64>> = (0..nn)
            .map(|_| {
                let mut v = rand_vec(&mut rng, nz, 1.0);
                v.rows_mut(n, m).add_scalar_mut(-0.5);
                v
            })
            .collect();
        let u_prev: Vec<DVector<f64>> = (0..nn).map(|_| rand_vec(&mut rng, k, 0.3)).collect();
        let lambda0 = (trial % 4 == 0).then(|| rand_vec(&mut rng, m, 1.0).abs());
        let Some((diff, fb)) =
            riccati_vs_clarabel(&c3, &x0, lambda0.as_ref(), Some(&u_prev), &g, &t)
        else {
            continue;
        };
        assert!(diff < 1e-6, "trial {trial}: {diff}");
        solved += 1;
        fell_back += usize::from(fb);
        let mut step = QpStep::new(&c3.lcs, &c3.options);
        step.setup(
            &c3.lcs,
            &c3.costs,
            &c3.options,
            &x0,
            lambda0.as_ref(),
            Some(&u_prev),
        );
        let out = step.solve(0, &g, &t).unwrap();
        let first = usize::from(lambda0.is_some());
        held += out.z[first..]
            .iter()
            .flat_map(|z| z.rows(n, m).iter().copied().collect::<Vec<_>>())
            .filter(|l| l.abs() < 1e-9)
            .count();
    }
    eprintln!("{solved} solved, {fell_back} finished by the dual active set, {held} forces at 0");
    assert!(solved >= 80, "{solved} solved");
    assert!(
        held >= 5 * solved,
        "{held} forces held at 0 over {solved} problems"
    );
    assert!(
        fell_back * 20 <= solved,
        "{fell_back} of {solved} fell back"
    );
}
