#!/usr/bin/env python3
"""Build the tray task's LCS with Drake, as dairlib's LCS factory does, and compare it with ctl's.

Dev tooling, not used at run time; tests/tray_c3.rs runs it when pydrake is installed and
skips it otherwise. Input: the JSON of
    ctl inspect tray-plan GAINS --x0 .. --problem
(a file argument, or stdin). The script reads GAINS' [c3] and [c3.model] (the file named in the
JSON, relative to the current directory) and builds the MPC model of Diss. 5.4.1 / c3.md 7.1 as a
Drake MultibodyPlant with a SceneGraph:
  - the end effector: a 0.37 kg body on three prismatic joints x, y, z (as dairlib's
    plate_end_effector_translation.urdf), with 1 mm spheres at [c3.model] ee_points;
  - the tray: a free body, a uniform solid cylinder (its collision geometry the same cylinder);
  - the supports' 1 mm spheres (or the wall box) welded to the world.
At the problem's x0 it then forms the LCS of c3.md 1.2 and 1.4 (Anitescu, semi-implicit Euler)
from what Drake computes, and nothing of ctl's:
  - M, the bias term, gravity (MultibodyPlant), differentiated by central differences;
  - Nq and Nq+ (MakeVelocityToQDotMap / MakeQDotToVelocityMap);
  - phi, the normal and the witness points of every pair
    (QueryObject.ComputeSignedDistancePairClosestPoints);
  - the witness points' translational Jacobians (CalcJacobianTranslationalVelocity), the contact
    frame (RotationMatrix.MakeFromOneVector(n, 0)) and the ray basis of c3.md 1.3.
So what is independent of ctl is the dynamics, the geometry and the Jacobians; the Anitescu
formulation itself is c3.md's in both.

Each contact's four rays are matched to ctl's by the permutation that fits best (Drake's normal
may point the other way, which reorders the rays); the permutation is printed. Printed: a
table (each contact's phi, the ray permutation, the largest relative difference per matrix) on
stderr, and one JSON line on stdout; exit status 1 when a relative difference exceeds --tol.
A level tray's side against the wall touches it along a segment, where Drake's witness point is
one arbitrary point of it and ctl's another: such states differ in the wall rows' lever arm.

Requires Python >= 3.11 (tomllib), pydrake and numpy (pip install drake).
"""
import argparse
import itertools
import json
import sys
import tomllib

import numpy as np
from pydrake.all import (
    AddMultibodyPlantSceneGraph,
    Box,
    CoulombFriction,
    Cylinder,
    DiagramBuilder,
    JacobianWrtVariable,
    PrismaticJoint,
    RigidTransform,
    RotationMatrix,
    SpatialInertia,
    Sphere,
)


def build(model):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    fr = CoulombFriction(0.5, 0.5)
    # The end effector: world -> x -> y -> z (massless links) -> plate (its rotational
    # inertia does not enter: the plate only translates).
    links = [plant.AddRigidBody(n, SpatialInertia.Zero()) for n in ("ee_link_x", "ee_link_y")]
    plate = plant.AddRigidBody(
        "plate", SpatialInertia.SolidSphereWithMass(model["ee_mass"], 0.01))
    chain = [plant.world_body()] + links + [plate]
    joints = []
    for i, axis in enumerate(np.eye(3)):
        joints.append(plant.AddJoint(PrismaticJoint(
            "ee_" + "xyz"[i], chain[i].body_frame(), chain[i + 1].body_frame(), axis)))
    tray = plant.AddRigidBody("tray", SpatialInertia.SolidCylinderWithMass(
        model["tray_mass"], model["tray_radius"], model["tray_length"], [0.0, 0.0, 1.0]))
    r = model["point_radius"]
    tray_id = plant.RegisterCollisionGeometry(
        tray, RigidTransform(), Cylinder(model["tray_radius"], model["tray_length"]), "tray", fr)
    pairs = []
    for i, p in enumerate(model["ee_points"]):
        g = plant.RegisterCollisionGeometry(plate, RigidTransform(p), Sphere(r), f"ee_{i}", fr)
        pairs.append((f"ee_{i}", g, model["mu"]["tray_ee"]))
    for i, p in enumerate(model.get("support_points", [])):
        g = plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform(p), Sphere(r), f"support_{i}", fr)
        pairs.append((f"support_{i}", g, model["mu"]["tray_supports"]))
    if "wall" in model:
        w = model["wall"]
        g = plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform(w["center"]), Box(*w["size"]), "wall", fr)
        pairs.append(("wall", g, model["mu"]["tray_wall"]))
    plant.Finalize()
    diagram = builder.Build()
    return plant, diagram, joints, tray, tray_id, pairs


def lcs_state_maps(plant, joints, tray):
    """Index maps between the LCS order (Diss. 5.4.1) and Drake's q, v."""
    qi = [j.position_start() for j in joints]
    vi = [j.velocity_start() for j in joints]
    fq, fv = tray.floating_positions_start(), tray.floating_velocities_start_in_v()
    q_map = qi + list(range(fq, fq + 7))  # ee xyz, tray qw qx qy qz, tray xyz
    v_map = vi + list(range(fv, fv + 6))  # ee v, tray omega (world), tray v (world)
    return np.array(q_map), np.array(v_map)


def drake_lcs(problem, model, dt):
    plant, diagram, joints, tray, tray_id, pairs = build(model)
    ctx = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    q_map, v_map = lcs_state_maps(plant, joints, tray)
    nq, nv = plant.num_positions(), plant.num_velocities()
    x0 = np.array(problem["x0"], float)
    q_l, v_l = x0[:10], x0[10:]

    def to_drake(q_lcs, v_lcs):
        q, v = np.zeros(nq), np.zeros(nv)
        q[q_map], v[v_map] = q_lcs, v_lcs
        return q, v

    def f(q_lcs, v_lcs, u):
        q, v = to_drake(q_lcs, v_lcs)
        plant.SetPositions(pc, q)
        plant.SetVelocities(pc, v)
        M = plant.CalcMassMatrix(pc)
        tau = plant.CalcGravityGeneralizedForces(pc) - plant.CalcBiasTerm(pc)
        tau[v_map[:3]] += u
        vd = np.linalg.solve(M, tau)
        return vd[v_map]

    u0 = np.zeros(3)
    h = 1e-6
    f0 = f(q_l, v_l, u0)
    Jq = np.column_stack([(f(q_l + h * e, v_l, u0) - f(q_l - h * e, v_l, u0)) / (2 * h)
                          for e in np.eye(10)])
    Jv = np.column_stack([(f(q_l, v_l + h * e, u0) - f(q_l, v_l - h * e, u0)) / (2 * h)
                          for e in np.eye(9)])
    Ju = np.column_stack([(f(q_l, v_l, u0 + h * e) - f(q_l, v_l, u0 - h * e)) / (2 * h)
                          for e in np.eye(3)])
    dv = f0 - Jq @ q_l - Jv @ v_l - Ju @ u0

    q, v = to_drake(q_l, v_l)
    plant.SetPositions(pc, q)
    plant.SetVelocities(pc, v)
    M = plant.CalcMassMatrix(pc)[np.ix_(v_map, v_map)]
    Nq = plant.MakeVelocityToQDotMap(pc).toarray()[np.ix_(q_map, v_map)]
    Nqp = plant.MakeQDotToVelocityMap(pc).toarray()[np.ix_(v_map, q_map)]

    query = plant.get_geometry_query_input_port().Eval(pc)
    inspector = query.inspector()
    Jn, Jt, phi, mus, names = [], [], [], [], []
    nd = model["friction_directions"]
    for name, gid, mu in pairs:
        sd = query.ComputeSignedDistancePairClosestPoints(gid, tray_id)
        jac = []
        for g, p in ((sd.id_A, sd.p_ACa), (sd.id_B, sd.p_BCb)):
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(g))
            p_B = inspector.GetPoseInFrame(g) @ p
            J = plant.CalcJacobianTranslationalVelocity(
                pc, JacobianWrtVariable.kV, body.body_frame(), p_B,
                plant.world_frame(), plant.world_frame())
            jac.append(J[:, v_map])
        R_WC = RotationMatrix.MakeFromOneVector(sd.nhat_BA_W, 0).matrix()
        basis = [np.array([1.0, 0.0, 0.0])]
        for t in range(nd):
            th = np.pi * t / nd
            row = np.array([0.0, np.cos(th), np.sin(th)])
            basis += [row, -row]
        Jp = np.array(basis) @ R_WC.T @ (jac[0] - jac[1])
        Jn.append(Jp[0])
        Jt.extend(Jp[1:])
        phi.append(sd.distance)
        mus.append(mu)
        names.append(name)
    Jn, Jt, phi = np.array(Jn), np.array(Jt), np.array(phi)
    nc = len(phi)
    Et = np.zeros((nc, 2 * nd * nc))
    for c in range(nc):
        Et[c, 2 * nd * c:2 * nd * (c + 1)] = 1.0
    mut = np.repeat(mus, 2 * nd)
    Jc = Et.T @ Jn + np.diag(mut) @ Jt
    Minv = np.linalg.inv(M)
    A = np.block([[np.eye(10) + dt * dt * Nq @ Jq, dt * Nq + dt * dt * Nq @ Jv],
                  [dt * Jq, np.eye(9) + dt * Jv]])
    B = np.vstack([dt * dt * Nq @ Ju, dt * Ju])
    d = np.concatenate([dt * dt * Nq @ dv, dt * dv])
    D = np.vstack([dt * dt * Nq @ Minv @ Jc.T, dt * Minv @ Jc.T])
    E = np.hstack([dt * Jc @ Jq + Et.T @ Jn @ Nqp / dt, Jc + dt * Jc @ Jv])
    F = dt * Jc @ Minv @ Jc.T
    H = dt * Jc @ Ju
    c = Et.T @ phi / dt + dt * Jc @ dv - Et.T @ Jn @ Nqp @ q_l / dt
    return dict(A=A, B=B, D=D, d=d, E=E, F=F, H=H, c=c), phi, names, nd


def match_rays(ours, theirs, nc, rays):
    """Per contact, the permutation of Drake's rays that best fits ctl's E rows."""
    perm = []
    for k in range(nc):
        blk = range(rays * k, rays * (k + 1))
        best = min(itertools.permutations(blk),
                   key=lambda p: np.abs(theirs["E"][list(p)] - ours["E"][list(blk)]).max())
        perm.extend(best)
    return np.array(perm)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("json", nargs="?", help="ctl inspect tray-plan --problem output (default stdin)")
    ap.add_argument("--tol", type=float, default=1e-5,
                    help="largest relative difference per matrix (default 1e-5)")
    a = ap.parse_args()
    out = json.load(open(a.json) if a.json else sys.stdin)
    p = out["problem"]
    with open(out["gains"], "rb") as fh:
        gains = tomllib.load(fh)
    model = dict(gains["c3"]["model"])
    model["mu"] = gains["c3"]["mu"]
    if model.get("contact_model", "anitescu") != "anitescu":
        raise SystemExit("only the Anitescu LCS is formed here")
    dt = out["dt"]
    theirs, phi, names, nd = drake_lcs(p, model, dt)
    ours = {k: np.array(p[k], float) for k in "ABDdEFHc"}
    rays = 2 * nd
    perm = match_rays(ours, theirs, len(phi), rays)
    theirs["D"] = theirs["D"][:, perm]
    theirs["F"] = theirs["F"][np.ix_(perm, perm)]
    for k in "EHc":
        theirs[k] = theirs[k][perm]
    rel, where = {}, {}
    for k in "ABDdEFHc":
        diff = np.abs(ours[k] - theirs[k])
        rel[k] = float(diff.max() / max(np.abs(theirs[k]).max(), 1e-12))
        where[k] = [int(i) for i in np.unravel_index(diff.argmax(), diff.shape)]
    worst = max(rel.values())
    print("contact   phi (Drake, m)  ray permutation (Drake's rays in ctl's order)", file=sys.stderr)
    for k, (n, ph) in enumerate(zip(names, phi)):
        rays_k = [int(i) for i in perm[rays * k:rays * (k + 1)] - rays * k]
        print(f"{n:10s} {ph:+.6f}       {rays_k}", file=sys.stderr)
    print("matrix  largest |ctl - Drake| / largest |Drake|, at", file=sys.stderr)
    for k in "ABDdEFHc":
        print(f"{k:6s}  {rel[k]:.2e}  {where[k]}", file=sys.stderr)
    print(json.dumps({"phi": dict(zip(names, map(float, phi))), "max_relative_difference": rel,
                      "tol": a.tol, "ok": bool(worst <= a.tol)}))
    sys.exit(0 if worst <= a.tol else 1)


if __name__ == "__main__":
    main()
