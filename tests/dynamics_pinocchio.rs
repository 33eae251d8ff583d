//! Rigid-body dynamics against reference values from Pinocchio 4.1.0
//! (`tests/fixtures/dynamics/*.json`, made by `tools/gen_dynamics_fixtures.py`).
//!
//! For >= 25 random states each of Cassie (springs, floating base), the Panda and the five-link
//! biped: M (with reflected inertia), C (with gravity), gravity, ABA accelerations, frame
//! positions, rotations, Jacobians, J̇v, centre of mass and its Jacobian agree to 1e-8 relative.

use ctl::model::{self, BaseKind, Data, Model};
use nalgebra::{DMatrix, DVector, Vector3};
use serde_json::Value;

const TOL: f64 = 1e-8;

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mat(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vecf).collect()
}

fn names(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().to_string())
        .collect()
}

fn close(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let err = got
        .iter()
        .zip(want)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        err <= TOL * scale,
        "{what}: max error {err:e} (scale {scale:e})\n got {got:?}\nwant {want:?}"
    );
}

struct Fixture {
    model: Model,
    json: Value,
    qmap: Vec<usize>, // fixture q index -> model q index
    vmap: Vec<usize>,
}

fn load(file: &str) -> Fixture {
    let dir = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{dir}/tests/fixtures/dynamics/{file}")).unwrap();
    let json: Value = serde_json::from_str(&text).unwrap();
    let base = match json["base"].as_str().unwrap() {
        "floating" => BaseKind::Floating,
        _ => BaseKind::Fixed,
    };
    let urdf = std::path::Path::new(dir).join(json["urdf"].as_str().unwrap());
    let mut model = model::urdf::from_urdf_file(&urdf, base).unwrap();
    for (joint, val) in json["armature"].as_object().unwrap() {
        model.set_armature(joint, val.as_f64().unwrap()).unwrap();
    }
    let qn = names(&json["q_names"]);
    let vn = names(&json["v_names"]);
    assert_eq!(qn.len(), model.nq);
    assert_eq!(vn.len(), model.nv);
    let qmap = qn.iter().map(|n| model.q_index(n).unwrap()).collect();
    let vmap = vn.iter().map(|n| model.v_index(n).unwrap()).collect();
    Fixture {
        model,
        json,
        qmap,
        vmap,
    }
}

fn permute(map: &[usize], x: &[f64], n: usize) -> DVector<f64> {
    let mut out = DVector::zeros(n);
    for (i, &j) in map.iter().enumerate() {
        out[j] = x[i];
    }
    out
}

/// Reads our vector back in fixture order.
fn unpermute(map: &[usize], x: &DVector<f64>) -> Vec<f64> {
    map.iter().map(|&j| x[j]).collect()
}

fn check_robot(file: &str) {
    let f = load(file);
    let m = &f.model;
    let mut data = Data::new(m);
    let total = f.json["meta"]["total_mass"].as_f64().unwrap();
    // A welded root link's mass (the Panda's link0) is part of the world, not of the model.
    if f.json["base"] == "floating" {
        assert!(
            (m.total_mass() - total).abs() < 1e-9 * total,
            "total mass {}",
            m.total_mass()
        );
    } else {
        assert!(
            m.total_mass() <= total + 1e-9,
            "total mass {}",
            m.total_mass()
        );
    }
    let states = f.json["states"].as_array().unwrap();
    assert!(states.len() >= 20);
    let nv = m.nv;
    let mut jac = DMatrix::zeros(6, nv);
    let mut jcom = DMatrix::zeros(3, nv);
    let mut sub_mass = vec![0.0; m.bodies.len()];
    let mut sub_moment = vec![Vector3::zeros(); m.bodies.len()];
    for (si, s) in states.iter().enumerate() {
        let q = permute(&f.qmap, &vecf(&s["q"]), m.nq);
        let v = permute(&f.vmap, &vecf(&s["v"]), nv);
        let tau = permute(&f.vmap, &vecf(&s["tau"]), nv);
        let tag = |w: &str| format!("{file} state {si}: {w}");

        let mm = model::crba::crba(m, &mut data, &q).clone();
        let want_m = mat(&s["M"]);
        for (r, row) in want_m.iter().enumerate() {
            let got: Vec<f64> = f.vmap.iter().map(|&c| mm[(f.vmap[r], c)]).collect();
            close(&tag(&format!("M row {r}")), &got, row);
        }
        let c = model::rnea::bias(m, &mut data, &q, &v).clone();
        close(&tag("C"), &unpermute(&f.vmap, &c), &vecf(&s["C"]));
        let g = model::rnea::gravity(m, &mut data, &q).clone();
        close(&tag("g"), &unpermute(&f.vmap, &g), &vecf(&s["g"]));
        let vdot = model::aba::aba(m, &mut data, &q, &v, &tau).clone();
        close(
            &tag("ABA"),
            &unpermute(&f.vmap, &vdot),
            &vecf(&s["vdot_aba"]),
        );

        model::kinematics::forward_velocity(m, &mut data, &q, &v);
        let com = model::com::com_jacobian(m, &data, &mut jcom, 0, &mut sub_mass, &mut sub_moment);
        close(&tag("com"), com.as_slice(), &vecf(&s["com"]));
        close(
            &tag("com (plain)"),
            model::com::com(m, &data).as_slice(),
            &vecf(&s["com"]),
        );
        for (r, row) in mat(&s["J_com"]).iter().enumerate() {
            let got: Vec<f64> = f.vmap.iter().map(|&cc| jcom[(r, cc)]).collect();
            close(&tag(&format!("J_com row {r}")), &got, row);
        }
        for (name, fr) in s["frames"].as_object().unwrap() {
            let id = m.frame_id(name).unwrap();
            let x = model::jacobian::frame_pose(m, &data, id);
            close(
                &tag(&format!("{name} p")),
                x.translation.vector.as_slice(),
                &vecf(&fr["p"]),
            );
            let rot = x.rotation.to_rotation_matrix().into_inner();
            for (r, row) in mat(&fr["R"]).iter().enumerate() {
                let got: Vec<f64> = (0..3).map(|cc| rot[(r, cc)]).collect();
                close(&tag(&format!("{name} R row {r}")), &got, row);
            }
            model::jacobian::frame(m, &data, id, &mut jac, 0);
            for (r, row) in mat(&fr["J"]).iter().enumerate() {
                let got: Vec<f64> = f.vmap.iter().map(|&cc| jac[(r, cc)]).collect();
                close(&tag(&format!("{name} J row {r}")), &got, row);
            }
            let frame = &m.frames[id];
            let p_w =
                model::jacobian::point_world(&data, frame.body, &frame.x_bf.translation.vector);
            let lin = model::jacobian::point_jdot_v(&data, frame.body, &p_w);
            let ang = model::jacobian::angular_jdot_v(&data, frame.body);
            let got = [ang.x, ang.y, ang.z, lin.x, lin.y, lin.z];
            close(&tag(&format!("{name} Jdot_v")), &got, &vecf(&fr["Jdot_v"]));
        }
    }
}

#[test]
fn cassie_with_springs_matches_pinocchio() {
    check_robot("cassie.json");
}

#[test]
fn panda_matches_pinocchio() {
    check_robot("panda.json");
}

#[test]
fn five_link_biped_matches_pinocchio() {
    check_robot("five_link.json");
}
