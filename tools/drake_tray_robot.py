#!/usr/bin/env python3
"""The tray retrieval's robot process in Drake's simulator (dev tooling, not run by tests).

The dissertation tuned Table 5.3's C3 parameters "in the Drake simulator using the hydroelastic
contact model" (Diss. 5.6.2) and moved them to hardware unchanged. This script is that
condition's stand-in for `ctl serve-sim`: a Drake MultibodyPlant of the Panda with the disk end
effector, the tray and its two supports, with hydroelastic contact, speaking the same LCM as
serve-sim (dairlib's lcmt_robot_output out, lcmt_robot_input in, the tray as
lcmt_object_state), so that `ctl run --endpoint` drives it with the project's controller:

    pip install drake lcm           # once (PyPI wheels; Linux x86_64 / macOS)
    cargo build --release
    python3 tools/drake_tray_robot.py --duration 30 &
    target/release/ctl run tasks/tray_retrieve.toml --endpoint "udpm://239.255.76.67:7667?ttl=0"

Multicast needs a route (a host with a network has one; else run both in a network
namespace with `ip link set lo up; ip route add 224.0.0.0/4 dev lo`). `--csv FILE` writes the tray and
plate positions every 10 ms. Measured with it (docs/studies/tray/README.md, twenty-second
round): the committed retrieve completes in Drake, Tables 5.3 / 5.4 fail as in `ctl`'s own
simulator.

The scene follows tasks/tray_retrieve.toml and robots/panda_plate.toml (URDF arm, the
robot's `home` pose, supports, tray), or with `--scene wall` tasks/tray_rotate.toml (the wall,
the tray on the plate; `--tray-yaw 0.78` or `-0.78`). Contact parameters are those of dairlib's
Franka simulation (examples/franka/urdf: tray.sdf compliant hydroelastic, modulus 3e7 Pa, Hunt-Crossley
dissipation 10 s/m; plate and supports rigid hydroelastic); the friction coefficients of the
pairs are Table 5.2's (tray/plate 0.5, tray/support 0.18; tray/wall 1.0), set per geometry so that Drake's
combination rule 2 m1 m2 / (m1 + m2) gives them. The arm's own sphere collisions are dropped.

The simulation runs at 1 kHz and is paced to at most real time; each step applies the newest
command. It waits for the first command before it starts, as serve-sim does.
"""

import argparse
import math
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# The three message types, as `src/endpoint/lcm/schema.rs` defines them (tests/lcm.rs checks
# that these files are its `lcm_text()`).
LCM_TYPE_DIR = os.path.join(ROOT, "tools", "lcmtypes")

HOME = [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81]  # robots/panda_plate.toml [poses.home]


def lcm_types():
    d = tempfile.mkdtemp(prefix="ctl_lcm_")
    for name in ("lcmt_robot_output", "lcmt_robot_input", "lcmt_object_state"):
        f = os.path.join(LCM_TYPE_DIR, name + ".lcm")
        subprocess.run(["lcm-gen", "--python", "--ppath", d, f], check=True, stdout=subprocess.DEVNULL)
    sys.path.insert(0, d)
    from dairlib import lcmt_object_state, lcmt_robot_input, lcmt_robot_output

    return lcmt_robot_output, lcmt_robot_input, lcmt_object_state


def build(args):
    from pydrake.all import (
        AddCompliantHydroelasticProperties,
        AddContactMaterial,
        AddMultibodyPlantSceneGraph,
        AddRigidHydroelasticProperties,
        Box,
        CoulombFriction,
        Cylinder,
        DiagramBuilder,
        DiscreteContactApproximation,
        Parser,
        ProximityProperties,
        RigidTransform,
        RotationMatrix,
        SpatialInertia,
        UnitInertia,
    )
    from pydrake.multibody.plant import ContactModel

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=args.dt)
    plant.set_contact_model(ContactModel.kHydroelasticWithFallback)
    plant.set_discrete_contact_approximation(
        {"sap": DiscreteContactApproximation.kSap, "lagged": DiscreteContactApproximation.kLagged,
         "similar": DiscreteContactApproximation.kSimilar, "tamsi": DiscreteContactApproximation.kTamsi}[args.solver])

    with open(os.path.join(ROOT, "robots/urdf/panda_plate.urdf")) as fh:
        urdf = fh.read()
    urdf = re.sub(r"<collision>.*?</collision>", "", urdf, flags=re.S)
    (arm,) = Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0", arm))

    # Friction per geometry such that 2 a b / (a + b) is Table 5.2's pair value (tray a = 1).
    def mu_for(pair):
        return pair / (2.0 - pair)

    def props(mu, modulus=None, hint=0.1, dissipation=args.dissipation):
        p = ProximityProperties()
        AddContactMaterial(dissipation=dissipation, friction=CoulombFriction(mu, mu), properties=p)
        if modulus is None:
            AddRigidHydroelasticProperties(hint, p)
        else:
            AddCompliantHydroelasticProperties(hint, modulus, p)
        return p

    plate = plant.GetBodyByName("plate", arm)
    plant.RegisterCollisionGeometry(plate, RigidTransform(), Cylinder(0.0725, 0.01), "plate",
                                    props(mu_for(args.mu_plate), hint=0.06))
    if args.scene == "supports":
        for side, y in (("left", 0.15), ("right", -0.15)):
            plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0.8, y, 0.455]),
                                            Box(0.4, 0.02, 0.048), "support_" + side,
                                            props(mu_for(args.mu_support), hint=1.0))
    else:
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0.6, 0.285, 0.35]),
                                        Box(0.5, 0.05, 0.7), "wall", props(mu_for(args.mu_wall), hint=1.0))
    r, h, m = 0.228, 0.022, 1.0
    tray_model = plant.AddModelInstance("tray")
    tray = plant.AddRigidBody("tray", tray_model,
                              SpatialInertia(m, np.zeros(3), UnitInertia.SolidCylinder(r, h, [0, 0, 1])))
    plant.RegisterCollisionGeometry(tray, RigidTransform(), Cylinder(r, h), "tray",
                                    props(1.0, modulus=args.modulus, hint=args.tray_hint))
    plant.Finalize()
    diagram = builder.Build()
    return plant, diagram, arm, tray


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--endpoint", default="udpm://239.255.76.67:7667?ttl=0")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--dt", type=float, default=0.001)
    ap.add_argument("--solver", default="lagged", choices=["sap", "lagged", "similar", "tamsi"])
    ap.add_argument("--modulus", type=float, default=3.0e7, help="tray hydroelastic modulus (Pa)")
    ap.add_argument("--tray-hint", type=float, default=0.18, help="tray mesh resolution hint (m)")
    ap.add_argument("--dissipation", type=float, default=10.0, help="Hunt-Crossley (s/m)")
    ap.add_argument("--mu-plate", type=float, default=0.5)
    ap.add_argument("--mu-support", type=float, default=0.18)
    ap.add_argument("--scene", default="supports", choices=["supports", "wall"],
                    help="tasks/tray_retrieve.toml's supports or tasks/tray_rotate.toml's wall")
    ap.add_argument("--mu-wall", type=float, default=1.0)
    ap.add_argument("--tray", type=float, nargs=3, default=None,
                    help="initial tray position (default: the scene's task's)")
    ap.add_argument("--tray-yaw", type=float, default=0.0)
    ap.add_argument("--object-rate", type=float, default=1000.0, help="tray states per second")
    ap.add_argument("--wait", type=float, default=30.0)
    ap.add_argument("--csv", default=None, help="write t, tray xyz, plate xyz every 10 ms")
    args = ap.parse_args()
    if args.tray is None:
        args.tray = [0.7, 0.0, 0.490] if args.scene == "supports" else [0.553, 0.018, 0.468]

    import lcm
    from pydrake.all import RigidTransform, RollPitchYaw, Simulator

    Out, In, Obj = lcm_types()
    plant, diagram, arm, tray = build(args)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    plant.SetPositions(pctx, arm, HOME)
    plant.SetFreeBodyPose(pctx, tray, RigidTransform(RollPitchYaw(0, 0, args.tray_yaw), args.tray))
    joints = ["panda_joint%d" % i for i in range(1, 8)]
    actuators = [j + "_motor" for j in joints]
    u = np.zeros(7)
    port = plant.get_actuation_input_port(arm)
    port.FixValue(pctx, u)
    sim.Initialize()

    lc = lcm.LCM(args.endpoint)
    got = {"n": 0, "utime": -1}

    def on_input(_ch, data):
        m = In.decode(data)
        idx = {n: i for i, n in enumerate(m.effort_names)}
        for k, a in enumerate(actuators):
            if a in idx:
                u[k] = m.efforts[idx[a]]
        got["n"] += 1
        got["utime"] = m.utime

    lc.subscribe("ROBOT_INPUT", on_input)
    plate = plant.GetBodyByName("plate", arm)
    csv = open(args.csv, "w") if args.csv else None
    if csv:
        csv.write("t,tray_x,tray_y,tray_z,tray_angle_deg,plate_x,plate_y,plate_z\n")

    state = Out()
    state.num_positions = state.num_velocities = state.num_efforts = 7
    state.position_names = joints
    state.velocity_names = [j + "dot" for j in joints]
    state.effort_names = actuators
    state.imu_accel = [0.0, 0.0, 0.0]

    def publish(t):
        state.utime = int(round(t * 1e6))
        state.position = list(plant.GetPositions(pctx, arm))
        state.velocity = list(plant.GetVelocities(pctx, arm))
        state.effort = list(u)
        lc.publish("ROBOT_STATE", state.encode())

    def publish_tray(t):
        X = plant.EvalBodyPoseInWorld(pctx, tray)
        V = plant.EvalBodySpatialVelocityInWorld(pctx, tray)
        qt = X.rotation().ToQuaternion()
        o = Obj()
        o.utime = int(round(t * 1e6))
        o.object_name = "tray"
        o.num_positions, o.num_velocities = 7, 6
        o.position = [qt.w(), qt.x(), qt.y(), qt.z()] + list(X.translation())
        o.velocity = list(V.rotational()) + list(V.translational())
        lc.publish("OBJECT_STATE", o.encode())
        return X

    t0 = time.time()
    while got["n"] == 0 and time.time() - t0 < args.wait:
        publish(0.0)
        publish_tray(0.0)
        lc.handle_timeout(5)
    if got["n"] == 0:
        sys.exit("no command within %.0f s" % args.wait)
    print("first command received; running %.1f s" % args.duration, flush=True)
    steps = int(round(args.duration / args.dt))
    obj_every = max(1, int(round(1.0 / (args.object_rate * args.dt))))
    start = time.time()
    for k in range(1, steps + 1):
        while lc.handle_timeout(0) > 0:
            pass
        port.FixValue(pctx, u)
        t = k * args.dt
        sim.AdvanceTo(t)
        publish(t)
        if k % obj_every == 0:
            X = publish_tray(t)
            if csv and k % 10 == 0:
                p = X.translation()
                z = X.rotation().matrix()[:, 2]
                ang = math.degrees(math.acos(max(-1.0, min(1.0, z[2]))))
                e = plant.EvalBodyPoseInWorld(pctx, plate).translation()
                csv.write("%.3f,%.5f,%.5f,%.5f,%.2f,%.5f,%.5f,%.5f\n" % (t, *p, ang, *e))
        ahead = t - (time.time() - start)
        if ahead > 0:
            time.sleep(ahead)
    wall = time.time() - start
    p = plant.EvalBodyPoseInWorld(pctx, tray).translation()
    print("done: %.1f s simulated in %.1f s wall; tray at [%.3f, %.3f, %.3f]" % (args.duration, wall, *p), flush=True)


if __name__ == "__main__":
    main()
