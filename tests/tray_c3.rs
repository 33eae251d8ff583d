//! The tray MPC from the gains files (Diss. §5.4.1, Tables 5.3/5.4): the LCS dimensions and
//! the cost parameterisation index for index, and one C3 solve per projection from the
//! Table 5.1 initial state (retrieval) and the 5.7.6 initial state (wall), with the Riccati
//! QP step agreeing with the dense solver.

use ctl::config::{load_gains, C3Gains};
use ctl::control::c3::tray::{NQ, NX};
use ctl::control::c3::{Projection, QpBackend, C3};
use ctl::task::c3::{tray_costs, tray_model, tray_mpc, tray_mpc_shifted, tray_options};
use nalgebra::DVector;

fn gains(name: &str) -> C3Gains {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("gains")
        .join(name);
    load_gains(path).expect("gains load").c3.expect("[c3]")
}

/// Table 5.1 initial state (tray on the supports of tasks/tray_rest.toml, centre at 0.490 m).
fn retrieval_x0() -> DVector<f64> {
    let mut x = DVector::zeros(NX);
    x.rows_mut(0, 3).copy_from_slice(&[0.55, 0.0, 0.45]);
    x[3] = 1.0;
    x.rows_mut(7, 3).copy_from_slice(&[0.7, 0.0, 0.490]);
    x
}

/// Table 5.1 first target (retrieve).
fn retrieval_target() -> DVector<f64> {
    let mut x = DVector::zeros(NX);
    x.rows_mut(0, 3).copy_from_slice(&[0.45, 0.0, 0.47]);
    x[3] = 1.0;
    x.rows_mut(7, 3).copy_from_slice(&[0.45, 0.0, 0.490]);
    x
}

#[test]
fn tray_costs_are_table_5_3_index_for_index() {
    let g = gains("tray_c3.toml");
    let model = tray_model(&g).unwrap();
    assert_eq!(model.num_contacts(), 7);
    assert_eq!(model.num_lambda(), 28);
    assert_eq!((model.mu_ee, model.mu_supports), (0.6, 0.1));
    let costs = tray_costs(
        &g,
        Projection::Miqp { big_m: 1000.0 },
        28,
        retrieval_target(),
    );
    let q_q = [
        150.0, 150.0, 150.0, 0.0, 1.0, 1.0, 0.0, 15000.0, 15000.0, 15000.0,
    ];
    let q_v = [5.0, 5.0, 15.0, 10.0, 10.0, 1.0, 5.0, 5.0, 5.0];
    assert_eq!(costs.q.len(), 6, "Q_0..Q_N, Q_f = Q");
    for q in &costs.q {
        for (i, &w) in q_q.iter().chain(&q_v).enumerate() {
            assert_eq!(q[(i, i)], 50.0 * w, "Q[{i}]");
        }
        assert_eq!(q.sum(), q.diagonal().sum(), "diagonal");
    }
    for (i, w) in [0.15, 0.15, 0.1].iter().enumerate() {
        assert_eq!(costs.r[0][(i, i)], 50.0 * w);
    }
    let block = |d: &DVector<f64>, x: f64, l: f64, u: f64| {
        assert_eq!(d.len(), 19 + 28 + 3);
        assert!(d.rows(0, 19).iter().all(|&v| v == x));
        assert!(d.rows(19, 28).iter().all(|&v| v == l));
        assert!(d.rows(47, 3).iter().all(|&v| v == u));
    };
    block(&costs.g, 0.1, 10.0, 0.1);
    block(&costs.u, 0.1, 10.0, 3.0);
    // dairlib's velocity weight (w_g.v, w_u.v) replaces w_Gx on the 9 velocities only.
    let mut gv = g.clone();
    gv.w_g.v = Some(0.01);
    gv.w_u.v = Some(0.02);
    let cv = tray_costs(
        &gv,
        Projection::Miqp { big_m: 1000.0 },
        28,
        retrieval_target(),
    );
    for (d, v) in [(&cv.g, 0.01), (&cv.u, 0.02)] {
        assert!(
            d.rows(0, 10).iter().all(|&w| w == 0.1),
            "positions keep w_x"
        );
        assert!(d.rows(10, 9).iter().all(|&w| w == v), "velocities");
    }
    assert_eq!(cv.g.rows(19, 31), costs.g.rows(19, 31), "λ and u unchanged");
    assert_eq!(cv.u.rows(19, 31), costs.u.rows(19, 31), "λ and u unchanged");
    // C3+ adds the η block (weight of λ).
    let c = tray_costs(&g, Projection::C3Plus, 28, retrieval_target());
    assert_eq!(c.g.len(), 78);
    assert!(c.g.rows(50, 28).iter().all(|&v| v == 10.0));
    let o = tray_options(&g, Projection::C3Plus);
    assert_eq!(
        (o.admm_iterations, o.rho_scale, o.end_on_qp_step),
        (2, 4.0, false)
    );
    assert_eq!(o.u_min.unwrap().as_slice(), &[-10.0, -10.0, 0.0]);
    assert_eq!(o.u_max.unwrap().as_slice(), &[10.0, 10.0, 30.0]);
    let (lo, hi) = (o.x_min.unwrap(), o.x_max.unwrap());
    assert_eq!(lo.rows(0, 3).as_slice(), &[0.4, -0.1, 0.35]);
    assert_eq!(hi.rows(0, 3).as_slice(), &[0.6, 0.1, 0.7]);
    assert!(lo.rows(3, 16).iter().all(|v| v.is_infinite()));
}

#[test]
fn wall_costs_are_table_5_4() {
    let g = gains("tray_wall_c3.toml");
    let model = tray_model(&g).unwrap();
    assert_eq!(model.num_contacts(), 4);
    assert_eq!(model.num_lambda(), 16);
    assert_eq!((model.mu_ee, model.mu_wall), (0.8, 1.0));
    let costs = tray_costs(
        &g,
        Projection::Miqp { big_m: 1000.0 },
        16,
        retrieval_target(),
    );
    assert_eq!(costs.q.len(), 5);
    let q_q = [
        10.0, 10.0, 150.0, 1000.0, 1000.0, 1000.0, 1000.0, 25.0, 25.0, 15000.0,
    ];
    let q_v = [5.0, 5.0, 5.0, 1.0, 1.0, 500.0, 5.0, 5.0, 5.0];
    for (i, &w) in q_q.iter().chain(&q_v).enumerate() {
        assert_eq!(costs.q[4][(i, i)], 50.0 * w, "Q[{i}]");
    }
    for (i, w) in [1.9, 0.5, 0.05].iter().enumerate() {
        assert_eq!(costs.r[0][(i, i)], 75.0 * w);
    }
    assert_eq!(costs.g[0], 0.5);
    assert_eq!(costs.g[19], 75.0);
    assert_eq!(costs.g[19 + 16], 1.25);
    assert_eq!(costs.u[19 + 16], 15.0);
    let o = tray_options(&g, Projection::C3Plus);
    assert_eq!((o.admm_iterations, o.rho_scale), (3, 5.0));
}

/// One solve: a real plan, consistent with the LCS, within the bounds.
fn check_plan(c3: &C3, x0: &DVector<f64>, what: &str) {
    let plan = c3.plan();
    assert!(!plan.fallback, "{what}: {:?}", c3.stats().failure);
    assert_eq!(c3.stats().qp_dense_fallbacks, 0, "{what}");
    assert!((plan.z[0].rows(0, NX) - x0).amax() < 1e-9, "{what}");
    let (lcs, _) = c3.lcs();
    let s = c3.lcs().1;
    for i in 0..lcs.horizon() {
        let next = lcs
            .knot(i)
            .next(&plan.x[i], &(&plan.lambda[i] / s), &plan.u[i]);
        assert!(
            (next - &plan.x[i + 1]).amax() < 1e-8,
            "{what}: dynamics at knot {i}"
        );
        let u = &plan.u[i];
        assert!(
            u[0] >= -10.0 - 1e-8 && u[0] <= 10.0 + 1e-8 && u[2] >= -1e-8 && u[2] <= 30.0 + 1e-8,
            "{what}: {u}"
        );
    }
    for i in 1..lcs.horizon() {
        let ee = plan.x[i].rows(0, 3);
        assert!(
            ee[0] >= 0.4 - 1e-8 && ee[0] <= 0.6 + 1e-8,
            "{what}: workspace {ee}"
        );
    }
}

#[test]
fn one_retrieval_solve_per_projection() {
    let g = gains("tray_c3.toml");
    let x0 = retrieval_x0();
    let mut first_inputs = Vec::new();
    for projection in [
        Projection::C3Plus,
        Projection::Qp { alpha: 0.01 },
        Projection::Miqp { big_m: 1000.0 },
    ] {
        let mut plans = Vec::new();
        for backend in [QpBackend::Riccati, QpBackend::Dense] {
            let model = tray_model(&g).unwrap();
            let lcs = model.lcs(&x0, g.n as usize, g.dt).unwrap();
            let costs = tray_costs(&g, projection, model.num_lambda(), retrieval_target());
            let mut opts = tray_options(&g, projection);
            opts.qp_backend = backend;
            let mut c3 = C3::new(lcs, costs, opts).unwrap();
            c3.solve(&x0).unwrap();
            check_plan(&c3, &x0, &format!("{projection:?} {backend:?}"));
            plans.push(c3.plan().clone());
        }
        // The Riccati step and the dense solver give the same plan.
        for (a, b) in plans[0].z.iter().zip(&plans[1].z) {
            assert!((a - b).amax() < 1e-5, "{projection:?}: {}", (a - b).amax());
        }
        first_inputs.push(plans[0].first_input(NX, 28, 3));
    }
    // Retrieval: the end effector is pushed toward the target (−x) and up under the tray.
    for u in &first_inputs {
        assert!(u[0] < -1.0, "{u}");
    }
}

#[test]
fn one_wall_solve_from_the_5_7_6_initial_state() {
    let g = gains("tray_wall_c3.toml");
    // Diss. 5.7.6: q_des and q_init (≈ 45° about z, 2 cm toward the wall).
    let mut x_des = DVector::zeros(NX);
    x_des
        .rows_mut(0, NQ)
        .copy_from_slice(&[0.55, 0.0, 0.469, 1.0, 0.0, 0.0, 0.0, 0.55, 0.0, 0.485]);
    let mut x0 = DVector::zeros(NX);
    x0.rows_mut(0, NQ)
        .copy_from_slice(&[0.55, 0.0, 0.469, 0.925, 0.0, 0.0, 0.38, 0.55, 0.02, 0.485]);
    let n = x0.rows(3, 4).norm();
    for i in 3..7 {
        x0[i] /= n;
    }
    let mut mpc = tray_mpc(&g, Projection::C3Plus, x_des).unwrap();
    mpc.solve(&x0).unwrap();
    check_plan(mpc.c3(), &x0, "wall C3+");
    assert_eq!(mpc.model().num_contacts(), 4);
}

#[test]
fn ctl_inspect_tray_plan_prints_the_open_loop_plan() {
    let ctl = || {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_ctl"));
        c.current_dir(env!("CARGO_MANIFEST_DIR"));
        c
    };
    let o = ctl()
        .args([
            "inspect",
            "tray-plan",
            "gains/tray_c3.toml",
            "--x0",
            "ee_x=0.55,ee_z=0.45,tray_x=0.7,tray_z=0.49",
            "--target",
            "ee_x=0.45,ee_z=0.47,tray_x=0.45,tray_z=0.49",
        ])
        .output()
        .expect("ctl runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["fallback"], false);
    assert_eq!(v["contacts"], 7);
    let knots = v["knots"].as_array().unwrap();
    assert_eq!(knots.len(), 5);
    let x0: Vec<f64> = serde_json::from_value(knots[0]["x"].clone()).unwrap();
    assert_eq!(&x0[..], retrieval_x0().as_slice());
    for k in knots {
        // The plan's forces come from the C3+ projection: complementary, hence ≥ 0.
        let f: Vec<f64> = serde_json::from_value(k["normal_force"].clone()).unwrap();
        assert_eq!(f.len(), 7);
        assert!(f.iter().all(|&f| f >= -1e-9), "{f:?}");
        let u: Vec<f64> = serde_json::from_value(k["u"].clone()).unwrap();
        assert!(
            u[2] >= -1e-9 && u[2] <= 30.0 + 1e-9 && u[0].abs() <= 10.0 + 1e-9,
            "{u:?}"
        );
    }
    // Bad input names the coordinate.
    let o = ctl()
        .args([
            "inspect",
            "tray-plan",
            "gains/tray_c3.toml",
            "--x0",
            "ee_q=1",
            "--target",
            "ee_x=0.5",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown coordinate `ee_q`"));
    // `--repeat 3`: the third of three solves from x0 with unshifted warm starts and the
    // input change penalised against the solve before, as the library's MPC gives it.
    let x0 = "ee_x=0.44,ee_z=0.51,tray_x=0.45,tray_z=0.526";
    let target = "ee_x=0.45,ee_z=0.59,tray_x=0.45,tray_z=0.605";
    let args = ["inspect", "tray-plan", "gains/tray_c3_sim.toml", "--x0", x0];
    let o = ctl()
        .args(args)
        .args(["--target", target, "--repeat", "3"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["repeat"], 3);
    let g = gains("tray_c3_sim.toml");
    let mut x = DVector::zeros(NX);
    x.rows_mut(0, 3).copy_from_slice(&[0.44, 0.0, 0.51]);
    x[3] = 1.0;
    x.rows_mut(7, 3).copy_from_slice(&[0.45, 0.0, 0.526]);
    let mut xd = DVector::zeros(NX);
    xd.rows_mut(0, 3).copy_from_slice(&[0.45, 0.0, 0.59]);
    xd[3] = 1.0;
    xd.rows_mut(7, 3).copy_from_slice(&[0.45, 0.0, 0.605]);
    let mut mpc = tray_mpc_shifted(&g, Projection::C3Plus, xd, Some(0)).unwrap();
    let first = mpc.solve(&x).unwrap().clone();
    mpc.solve(&x).unwrap();
    let third = mpc.solve(&x).unwrap().clone();
    let knots = v["knots"].as_array().unwrap();
    let mut moved: f64 = 0.0;
    for (i, kn) in knots.iter().enumerate() {
        let u: Vec<f64> = serde_json::from_value(kn["u_qp"].clone()).unwrap();
        for j in 0..3 {
            assert!(
                (u[j] - third.u[i][j]).abs() < 1e-9,
                "knot {i}: {u:?} vs {}",
                third.u[i]
            );
            moved = moved.max((third.u[i][j] - first.u[i][j]).abs());
        }
    }
    // The repeats matter: the third plan is not the first.
    assert!(moved > 1e-6, "{moved}");
}

/// The C3+ solve of both tray instances (Table 5.1 start with Table 5.3; the 5.7.6 start with
/// Table 5.4, wall contact) re-done by an independent implementation: `tools/c3_osqp_check.py`
/// writes the QP step as one sparse QP solved by OSQP (the reference's solver, c3.md §2.2),
/// computes scale_lcs itself and runs its own projection, dual update and ρ schedule from
/// c3.md. It reads the instance from `ctl inspect tray-plan --problem` and compares its final-QP
/// x, u, λ and the plan's u with ctl's (tight OSQP tolerances, so the check is of the
/// algorithm). Skipped with a reason when Python's numpy/scipy/osqp are missing.
#[test]
fn an_independent_osqp_c3_plus_gives_the_same_tray_plans() {
    if python_lacks("numpy, scipy, osqp", "pip install osqp") {
        return;
    }
    let cases = [
        (
            "tray_c3.toml",
            "ee_x=0.553,ee_z=0.452,tray_x=0.7,tray_z=0.49",
            "ee_x=0.45,ee_z=0.475,tray_x=0.45,tray_z=0.49",
        ),
        (
            "tray_wall_c3.toml",
            "ee_x=0.55,ee_z=0.469,tray_qw=0.925,tray_qz=0.38,tray_x=0.55,tray_y=0.02,tray_z=0.485",
            "ee_x=0.55,ee_z=0.469,tray_x=0.55,tray_z=0.485",
        ),
    ];
    for (file, x0, target) in cases {
        let v = independent_check(
            "tools/c3_osqp_check.py",
            &["--tol", "1e-6"],
            file,
            x0,
            target,
        );
        println!("{file}: {}", v["max_abs_difference"]);
    }
}

/// Whether python3 cannot import `modules` (then the test is skipped, with the reason and
/// `install` printed).
fn python_lacks(modules: &str, install: &str) -> bool {
    let probe = std::process::Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .output();
    let lacks = !probe.is_ok_and(|o| o.status.success());
    if lacks {
        println!("skipped: python3 cannot import {modules} ({install})");
    }
    lacks
}

/// Pipes `ctl inspect tray-plan GAINS --problem --x0 X0 --target TARGET` into the Python tool
/// `tool` (with `args`) and returns the JSON line it prints, asserting that the tool exits
/// successfully and reports `"ok": true`.
fn independent_check(
    tool: &str,
    args: &[&str],
    file: &str,
    x0: &str,
    target: &str,
) -> serde_json::Value {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let plan = std::process::Command::new(env!("CARGO_BIN_EXE_ctl"))
        .current_dir(root)
        .args([
            "inspect",
            "tray-plan",
            "--problem",
            "--x0",
            x0,
            "--target",
            target,
        ])
        .arg(format!("gains/{file}"))
        .output()
        .expect("ctl runs");
    assert!(
        plan.status.success(),
        "{}",
        String::from_utf8_lossy(&plan.stderr)
    );
    let mut check = std::process::Command::new("python3")
        .current_dir(root)
        .arg(root.join(tool))
        .args(args)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python3 runs");
    use std::io::Write;
    check
        .stdin
        .take()
        .expect("stdin")
        .write_all(&plan.stdout)
        .expect("write the instance");
    let out = check.wait_with_output().expect("check finishes");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{file} at {x0}: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("json");
    assert_eq!(v["ok"], true, "{file} at {x0}: {v}");
    v
}

/// The tray LCS (c3.md 1.2-1.4: A, B, D, d, E, F, H, c at x0) built independently in Drake by
/// `tools/drake_lcs_check.py`, as dairlib's LCS factory builds it: a MultibodyPlant of the
/// 5.4.1 model (the end effector on three prismatic joints, the tray a free body) for M, the
/// bias and gravity terms, Nq and Nq+, and its SceneGraph's signed-distance queries and the
/// plant's Jacobians for phi, the normals and the witness points. Four states: Table 5.1's
/// start (tray resting on the supports, plate 22 mm below); a tray tilted and turned by 0.4
/// rad, moving and spinning, with the plate and one support penetrating it; a plate point past
/// the tray's near rim (nearest feature the rim, not the bottom face); the wall task with a
/// tilted tray 2 mm from the wall (Drake's cylinder-box query is iterative, so the tolerance is
/// looser there). Skipped with a reason when pydrake is missing.
#[test]
fn the_tray_lcs_is_the_one_drake_builds() {
    if python_lacks("numpy, pydrake.all", "pip install drake") {
        return;
    }
    let tilted = "tray_qw=0.980066578,tray_qx=0.061473531,tray_qy=0.040982354,tray_qz=0.184420592";
    let retrieve_target = "ee_x=0.45,ee_z=0.475,tray_x=0.45,tray_z=0.49";
    let cases = [
        (
            "tray_c3.toml",
            "ee_x=0.553,ee_z=0.452,tray_x=0.7,tray_z=0.49".to_owned(),
            retrieve_target,
            "1e-7",
        ),
        (
            "tray_c3.toml",
            format!(
                "ee_x=0.52,ee_y=0.01,ee_z=0.466,{tilted},tray_x=0.56,tray_y=0.02,tray_z=0.482,\
                 ee_vx=0.1,ee_vz=0.05,tray_wx=0.3,tray_wy=-0.2,tray_wz=0.5,tray_vx=0.1,\
                 tray_vy=0.05,tray_vz=-0.02"
            ),
            retrieve_target,
            "1e-7",
        ),
        (
            "tray_c3.toml",
            "ee_x=0.43,ee_z=0.47,tray_x=0.7,tray_z=0.49,tray_wy=0.4,ee_vx=-0.2".to_owned(),
            retrieve_target,
            "1e-7",
        ),
        (
            "tray_wall_c3.toml",
            format!(
                "ee_x=0.55,ee_y=0.02,ee_z=0.47,{tilted},tray_x=0.56,tray_y=0.03,tray_z=0.485,\
                 tray_wz=0.5,tray_vy=0.05,ee_vy=0.1"
            ),
            "ee_x=0.55,ee_z=0.469,tray_x=0.55,tray_z=0.485",
            "1e-4",
        ),
    ];
    let mut phi = Vec::new();
    for (file, x0, target, tol) in &cases {
        let v = independent_check(
            "tools/drake_lcs_check.py",
            &["--tol", tol],
            file,
            x0,
            target,
        );
        println!("{file}: {}", v["max_relative_difference"]);
        phi.push(v["phi"].clone());
    }
    // The states are the ones meant. Table 5.1's start: the tray rests on the supports, the
    // plate points (top 0.452 + 0.004 + 0.001 m) are 22 mm below its bottom (0.479 m).
    for i in 0..4 {
        let p = phi[0][format!("support_{i}")].as_f64().unwrap();
        assert!(p.abs() < 1e-9, "support_{i}: {p}");
    }
    for i in 0..3 {
        let p = phi[0][format!("ee_{i}")].as_f64().unwrap();
        assert!((p - 0.022).abs() < 1e-9, "ee_{i}: {p}");
    }
    // The tilted tray is penetrated by a plate point and a support; the wall is 2 mm away.
    let min = |v: &serde_json::Value| {
        v.as_object()
            .unwrap()
            .values()
            .map(|p| p.as_f64().unwrap())
            .fold(f64::INFINITY, f64::min)
    };
    assert!(min(&phi[1]) < -0.001, "{}", phi[1]);
    let wall = phi[3]["wall"].as_f64().unwrap();
    assert!((0.001..0.003).contains(&wall), "wall: {wall}");
}

#[test]
fn penalize_input_change_false_puts_r_on_the_input_itself() {
    // `penalize_input_change` (c3.md §8.1): with the default the QP step's R acts on u − ū, ū
    // the previous solve's inputs, so a second solve from the same state is pulled toward the
    // first plan's inputs and differs from it; with `false` R acts on u, the solve has no
    // memory of the last plan, and a repeated solve gives the same plan.
    let x0 = retrieval_x0();
    let mut spread = Vec::new();
    // A file without the key gets the default.
    assert!(gains("tray_c3_sim.toml").penalize_input_change);
    for expect in [true, false] {
        let mut g = gains("tray_c3.toml");
        if !expect {
            let src = std::fs::read_to_string(
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("gains/tray_c3.toml"),
            )
            .unwrap();
            assert_eq!(src.matches("penalize_input_change = true\n").count(), 1);
            let src = src.replace(
                "penalize_input_change = true\n",
                "penalize_input_change = false\n",
            );
            let dir = tempfile::tempdir().unwrap();
            let robot = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots");
            let src = src.replace("../robots/", &format!("{}/", robot.display()));
            std::fs::write(dir.path().join("g.toml"), src).unwrap();
            g = load_gains(dir.path().join("g.toml")).unwrap().c3.unwrap();
        }
        assert_eq!(g.penalize_input_change, expect);
        let projection = Projection::C3Plus;
        let opts = tray_options(&g, projection);
        assert_eq!(opts.penalize_input_change, expect);
        let model = tray_model(&g).unwrap();
        let lcs = model.lcs(&x0, g.n as usize, g.dt).unwrap();
        let costs = tray_costs(&g, projection, model.num_lambda(), retrieval_target());
        let mut c3 = C3::new(lcs, costs, opts).unwrap();
        c3.solve(&x0).unwrap();
        check_plan(&c3, &x0, "first");
        let first = c3.plan().clone();
        c3.solve(&x0).unwrap();
        check_plan(&c3, &x0, "second");
        let second = c3.plan();
        let d = first
            .u
            .iter()
            .zip(&second.u)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        spread.push(d);
    }
    assert!(spread[0] > 1e-3, "input change penalized: {}", spread[0]);
    assert!(spread[1] < 1e-6, "R on u: {}", spread[1]);
}

/// A task's per-target projection gives the tray MPC a second C3 solver: it has warm starts of
/// its own (Diss. 5.5.3), so switching to it and back leaves the first solver's next plan as if
/// it had never been switched away from, and its own plan is that of an MPC with that
/// projection alone.
#[test]
fn a_second_solver_in_the_tray_mpc_keeps_its_own_warm_starts() {
    let g = gains("tray_c3_sim.toml");
    let target = retrieval_target();
    let x0 = retrieval_x0();
    let mut x1 = x0.clone();
    x1[0] -= 0.01; // the plate 1 cm closer to the robot, the tray lifted 2 mm
    x1[9] += 0.002;
    let miqp = Projection::Miqp { big_m: 1000.0 };
    let mut plus_only = tray_mpc(&g, Projection::C3Plus, target.clone()).unwrap();
    let mut miqp_only = tray_mpc(&g, miqp, target.clone()).unwrap();
    let mut both = tray_mpc(&g, Projection::C3Plus, target.clone()).unwrap();
    let m = both.model().num_lambda();
    let costs = tray_costs(&g, miqp, m, target.clone());
    let i = both.add_solver(costs, tray_options(&g, miqp)).unwrap();
    assert_eq!((i, both.selected()), (1, 0), "adding does not select");
    let diff = |a: &ctl::control::c3::C3Plan, b: &ctl::control::c3::C3Plan| {
        a.z.iter()
            .zip(&b.z)
            .map(|(x, y)| (x - y).amax())
            .fold(0.0, f64::max)
    };
    let a0 = plus_only.solve(&x0).unwrap().clone();
    let b0 = both.solve(&x0).unwrap().clone();
    assert!(diff(&a0, &b0) < 1e-12, "C3+ first solve");
    both.select(1).unwrap();
    let m0 = miqp_only.solve(&x0).unwrap().clone();
    let b1 = both.solve(&x0).unwrap().clone();
    assert_eq!(b1.z[0].len(), m0.z[0].len());
    assert!(diff(&m0, &b1) < 1e-12, "MIQP solve");
    both.select(0).unwrap();
    let a1 = plus_only.solve(&x1).unwrap().clone();
    let b2 = both.solve(&x1).unwrap().clone();
    assert!(diff(&a1, &b2) < 1e-12, "C3+ warm-started second solve");
    // The two projections give different plans here, so the checks above can fail.
    let u = |p: &ctl::control::c3::C3Plan| p.u[0].clone();
    assert!((u(&a0) - u(&m0)).amax() > 1e-3, "{} vs {}", u(&a0), u(&m0));
    assert!(both.select(2).is_err());
}

/// `[c3.model] contact_cutoff` (5 cm, as gains/tray_c3_sim.toml had it from the study's ninth to
/// its fifteenth round; the closed loop no longer needs it there): the MIQP plan for a tray
/// lifted 11 cm above its supports, resting off-centre on the plate (where the closed loop's
/// MIQP lift stalled, docs/studies/tray/README.md, "Ninth round"), puts force on the far
/// supports without the cutoff, made complementary by moving the projection's copy of the
/// tray. With the cutoff the supports carry nothing at any knot, and the plate carries more
/// of the tray's weight at the first knot. A cutoff that also dropped the near plate contacts,
/// or none at all, fails this.
#[test]
fn the_contact_cutoff_removes_the_phantom_support_forces_of_a_lifted_tray() {
    let state = |ee: [f64; 3], tray: [f64; 3]| {
        let mut x = DVector::zeros(NX);
        x.rows_mut(0, 3).copy_from_slice(&ee);
        x[3] = 1.0;
        x.rows_mut(7, 3).copy_from_slice(&tray);
        x
    };
    let x0 = state([0.454, 0.0, 0.574], [0.519, 0.0, 0.5895]);
    let target = state([0.45, 0.0, 0.59], [0.45, 0.0, 0.605]);
    let miqp = Projection::Miqp { big_m: 1000.0 };
    // (support force at any knot, plate force at knot 0), N.
    let forces = |g: &C3Gains| {
        let mut mpc = tray_mpc_shifted(g, miqp, target.clone(), Some(0)).unwrap();
        let plan = mpc.solve(&x0).unwrap().clone();
        let model = mpc.model();
        let names = model.contact_names();
        let mut support: f64 = 0.0;
        let mut plate0 = 0.0;
        for (i, lambda) in plan.lambda.iter().enumerate() {
            let n = model.normal_forces(lambda.as_slice());
            for (name, f) in names.iter().zip(&n) {
                if name.starts_with("support") {
                    support = support.max(*f);
                } else if i == 0 {
                    plate0 += f;
                }
            }
        }
        (support, plate0)
    };
    let without = gains("tray_c3_sim.toml");
    assert_eq!(without.model.as_ref().unwrap().contact_cutoff, None);
    let mut g = without.clone();
    g.model.as_mut().unwrap().contact_cutoff = Some(0.05);
    let (support, plate) = forces(&g);
    assert_eq!(support, 0.0, "with the cutoff");
    let (support_without, plate_without) = forces(&without);
    assert!(
        support_without > 0.5,
        "{support_without} N without the cutoff"
    );
    assert!(
        plate > plate_without + 2.0 && plate > 0.8 * 9.81,
        "plate {plate} N with the cutoff, {plate_without} N without"
    );
}
