#!/usr/bin/env python3
"""Generate reference rigid-body-dynamics fixtures from Pinocchio.

Dev tool only: CI never runs it, and the Rust tests only read the JSON it writes.

How to run (from the repository root):

    pip install pin numpy          # PyPI package "pin" = Pinocchio (fixtures made with 4.1.0)
    python3 tools/gen_dynamics_fixtures.py

It reads robots/urdf/{cassie_v2_dynamic_motions,panda_arm,five_link_biped}.urdf and writes
tests/fixtures/dynamics/{cassie,panda,five_link}.json. The README.md next to them is
hand-written (provenance and layout); update it if you change this script.
The random states come from a fixed seed, so regeneration is deterministic for a
given numpy/Pinocchio version.

All stored quantities are in OUR conventions (see tests/fixtures/dynamics/README.md):
  * floating base q = [qw, qx, qy, qz, x, y, z, joints...]
    (Pinocchio: [x, y, z, qx, qy, qz, qw, joints...]);
  * floating base v = [wx, wy, wz, vx, vy, vz, joints...], angular velocity and linear
    velocity of the base origin both in WORLD axes (Pinocchio: [v_body_linear, w_body]);
  * continuous (unbounded revolute) joints are a plain angle theta (Pinocchio: [cos, sin]);
  * 6-row Jacobians / accelerations are [angular; linear] in world-aligned axes at the
    frame origin;
  * gravity (0, 0, -9.81); reflected rotor inertia ("armature") on the diagonal of M.

The script asserts a number of internal consistency checks (see check_* below) and
refuses to write anything if one fails.
"""

import json
import math
import os
import sys
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pinocchio as pin

SEED = 20240614
N_RANDOM = 25
GRAVITY = np.array([0.0, 0.0, -9.81])
PLACEHOLDER_LIMIT = 1000.0  # |limit| >= this means "unlimited" -> [-pi, pi]
PRISMATIC_RANGE = (-1.0, 1.0)
V_RANGE = 2.0
TAU_RANGE = 20.0

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT_DIR = os.path.join(REPO, "tests", "fixtures", "dynamics")
GENERATOR = "tools/gen_dynamics_fixtures.py"

ROBOTS = [
    {
        "key": "cassie",
        "urdf": "robots/urdf/cassie_v2_dynamic_motions.urdf",
        "floating": True,
        "armature": {
            "hip_roll_left": 0.038125,
            "hip_roll_right": 0.038125,
            "hip_yaw_left": 0.038125,
            "hip_yaw_right": 0.038125,
            "hip_pitch_left": 0.09344,
            "hip_pitch_right": 0.09344,
            "knee_left": 0.09344,
            "knee_right": 0.09344,
            "toe_left": 0.01225,
            "toe_right": 0.01225,
        },
        "frames": ["pelvis", "thigh_left", "heel_spring_left", "toe_left", "toe_right"],
    },
    {
        "key": "panda",
        "urdf": "robots/urdf/panda_arm.urdf",
        "floating": False,
        "armature": {
            "panda_joint1": 0.605721456,
            "panda_joint2": 0.605721456,
            "panda_joint3": 0.462474144,
            "panda_joint4": 0.462474144,
            "panda_joint5": 0.205544064,
            "panda_joint6": 0.205544064,
            "panda_joint7": 0.205544064,
        },
        "frames": ["panda_link4", "panda_link7", "panda_link8"],
    },
    {
        "key": "five_link",
        "urdf": "robots/urdf/five_link_biped.urdf",
        "floating": False,
        "armature": {},
        "frames": ["torso", "left_lower_leg", "right_lower_leg", "left_foot"],
    },
]

TOL = 1e-10


# --------------------------------------------------------------------------- helpers


def urdf_joint_info(path):
    """name -> (type, lower, upper) straight from the URDF file."""
    info = {}
    root = ET.parse(path).getroot()
    for j in root.findall("joint"):
        lim = j.find("limit")
        lo = hi = None
        if lim is not None and lim.get("lower") is not None:
            lo = float(lim.get("lower"))
            hi = float(lim.get("upper"))
        info[j.get("name")] = (j.get("type"), lo, hi)
    return info


def random_unit_quaternion(rng):
    """Uniform on SO(3) (Shoemake). Returns (w, x, y, z); sign of w not normalised."""
    u1, u2, u3 = rng.uniform(0.0, 1.0, 3)
    a, b = math.sqrt(1.0 - u1), math.sqrt(u1)
    x = a * math.sin(2 * math.pi * u2)
    y = a * math.cos(2 * math.pi * u2)
    z = b * math.sin(2 * math.pi * u3)
    w = b * math.cos(2 * math.pi * u3)
    return np.array([w, x, y, z])


class Robot:
    """Pinocchio model plus the maps between OUR coordinates and Pinocchio's."""

    def __init__(self, spec):
        self.spec = spec
        path = os.path.join(REPO, spec["urdf"])
        if spec["floating"]:
            self.model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
        else:
            self.model = pin.buildModelFromUrdf(path)
        self.model.gravity.linear = GRAVITY.copy()
        self.urdf = urdf_joint_info(path)
        m = self.model

        # OUR coordinate layout, in Pinocchio joint order (depth first).
        # Each entry: (joint id, kind, our q index start, our v index start)
        self.q_names, self.v_names, self.layout = [], [], []
        nq = nv = 0
        for jid in range(1, m.njoints):
            jm = m.joints[jid]
            name = m.names[jid]
            short = jm.shortname()
            if short == "JointModelFreeFlyer":
                kind = "freeflyer"
                self.q_names += ["base_qw", "base_qx", "base_qy", "base_qz", "base_x", "base_y", "base_z"]
                self.v_names += ["base_wx", "base_wy", "base_wz", "base_vx", "base_vy", "base_vz"]
                dq, dv = 7, 6
            elif short.startswith("JointModelRUB"):  # unbounded revolute: [cos, sin]
                kind = "unbounded"
                self.q_names.append(name)
                self.v_names.append(name + "dot")
                dq, dv = 1, 1
            elif jm.nq == 1 and jm.nv == 1:
                kind = "scalar"
                self.q_names.append(name)
                self.v_names.append(name + "dot")
                dq, dv = 1, 1
            else:
                raise RuntimeError("unsupported joint %s (%s)" % (name, short))
            self.layout.append((jid, kind, nq, nv))
            nq += dq
            nv += dv
        self.nq, self.nv = nq, nv
        assert nv == m.nv

        # Armature (reflected rotor inertia), by joint name.
        arm = np.zeros(m.nv)
        self.armature = {}
        for jid, kind, _, _ in self.layout:
            if kind == "freeflyer":
                continue
            name = m.names[jid]
            val = float(spec["armature"].get(name, 0.0))
            self.armature[name] = val
            arm[m.joints[jid].idx_v] = val
        unknown = set(spec["armature"]) - set(self.armature)
        assert not unknown, unknown
        self.model.armature = arm
        self.data = m.createData()

        self.frame_ids = {}
        for fname in spec["frames"]:
            if not m.existBodyName(fname):
                print("  frame %s not present in %s, skipped" % (fname, spec["key"]))
                continue
            self.frame_ids[fname] = m.getFrameId(fname, pin.FrameType.BODY)
        self.frame_names = list(self.frame_ids)

    # --- coordinate maps -------------------------------------------------------

    def q_to_pin(self, q):
        m = self.model
        qp = np.zeros(m.nq)
        for jid, kind, iq, _ in self.layout:
            jq = m.joints[jid].idx_q
            if kind == "freeflyer":
                qw, qx, qy, qz, x, y, z = q[iq:iq + 7]
                qp[jq:jq + 7] = [x, y, z, qx, qy, qz, qw]
            elif kind == "unbounded":
                qp[jq:jq + 2] = [math.cos(q[iq]), math.sin(q[iq])]
            else:
                qp[jq] = q[iq]
        return qp

    def base_rotation(self, q):
        """R (world from base) for OUR q; identity for fixed base."""
        for jid, kind, iq, _ in self.layout:
            if kind == "freeflyer":
                qw, qx, qy, qz = q[iq:iq + 4]
                return pin.Quaternion(qw, qx, qy, qz).normalized().toRotationMatrix(), self.model.joints[jid].idx_v, iq
        return None, None, None

    def T(self, q):
        """v_pin = T(q) v_ours."""
        m = self.model
        T = np.zeros((m.nv, m.nv))
        for jid, kind, _, iv in self.layout:
            jv = m.joints[jid].idx_v
            if kind == "freeflyer":
                R, _, _ = self.base_rotation(q)
                T[jv:jv + 3, iv + 3:iv + 6] = R.T  # pin linear (body) <- our linear (world)
                T[jv + 3:jv + 6, iv:iv + 3] = R.T  # pin angular (body) <- our angular (world)
            else:
                T[jv, iv] = 1.0
        return T

    def a0_pin(self, q, v):
        """Pinocchio acceleration corresponding to OUR vdot = 0 (Tdot v)."""
        a0 = np.zeros(self.model.nv)
        R, jv, _ = self.base_rotation(q)
        if R is not None:
            assert jv == 0
            w_world, v_world = v[0:3], v[3:6]  # freeflyer is the first joint (iv == 0)
            a0[jv:jv + 3] = -R.T @ np.cross(w_world, v_world)
        return a0

    # --- sampling --------------------------------------------------------------

    def zero_state(self):
        q = np.zeros(self.nq)
        for _, kind, iq, _ in self.layout:
            if kind == "freeflyer":
                q[iq:iq + 7] = [1, 0, 0, 0, 0, 0, 1]
        return q, np.zeros(self.nv), np.zeros(self.nv)

    def random_state(self, rng):
        m = self.model
        q = np.zeros(self.nq)
        for jid, kind, iq, _ in self.layout:
            name = m.names[jid]
            if kind == "freeflyer":
                q[iq:iq + 4] = random_unit_quaternion(rng)
                q[iq + 4:iq + 6] = rng.uniform(-1.0, 1.0, 2)
                q[iq + 6] = rng.uniform(0.5, 1.5)
                continue
            jtype, lo, hi = self.urdf[name]
            if jtype == "prismatic":
                lo, hi = PRISMATIC_RANGE
            elif jtype == "continuous" or lo is None or max(abs(lo), abs(hi)) >= PLACEHOLDER_LIMIT:
                lo, hi = -math.pi, math.pi
            q[iq] = rng.uniform(lo, hi)
        v = rng.uniform(-V_RANGE, V_RANGE, self.nv)
        tau = rng.uniform(-TAU_RANGE, TAU_RANGE, self.nv)
        return q, v, tau

    # --- dynamics in our coordinates ------------------------------------------

    def evaluate(self, q, v, tau):
        m, d = self.model, self.data
        qp = self.q_to_pin(q)
        T = self.T(q)
        vp = T @ v
        a0 = self.a0_pin(q, v)

        Mp = pin.crba(m, d, qp).copy()
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        M = T.T @ Mp @ T
        C = T.T @ pin.rnea(m, d, qp, vp, a0)
        g = T.T @ pin.rnea(m, d, qp, np.zeros(m.nv), np.zeros(m.nv))
        vdot = np.linalg.solve(M, tau - C)

        # ABA through Pinocchio: tau_ours = T^T tau_pin, vdot_ours = T^-1 (a_pin - a0).
        Tinv = np.linalg.inv(T)
        a_pin = pin.aba(m, d, qp, vp, Tinv.T @ tau)
        vdot_aba_pin = Tinv @ (a_pin - a0)
        check(vdot_aba_pin, vdot, 1e-9, "aba vs solve(M, tau - C)")

        # M vdot + C == T^T rnea(q, v_pin, T vdot + a0) for a random vdot.
        vd = self.check_rng.uniform(-3, 3, m.nv)
        check(M @ vd + C, T.T @ pin.rnea(m, d, qp, vp, T @ vd + a0), TOL, "M vdot + C vs rnea")
        check(g, T.T @ pin.computeGeneralizedGravity(m, d, qp), TOL, "g vs computeGeneralizedGravity")
        check(M, M.T, TOL, "M symmetric")

        # Kinematics.
        pin.forwardKinematics(m, d, qp, vp, a0)
        pin.computeJointJacobians(m, d, qp)
        pin.updateFramePlacements(m, d)
        frames = {}
        for fname, fid in self.frame_ids.items():
            oMf = d.oMf[fid]
            Jp = pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            J = np.vstack([Jp[3:6], Jp[0:3]]) @ T
            acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            frames[fname] = {
                "p": oMf.translation.copy(),
                "R": oMf.rotation.copy(),
                "J": J,
                "Jdot_v": np.concatenate([acc.angular, acc.linear]),
            }
        com = pin.centerOfMass(m, d, qp, False).copy()
        Jcom = pin.jacobianCenterOfMass(m, d, qp, False).copy() @ T
        com_acc = pin.centerOfMass(m, d, qp, vp, a0, False)  # sets d.acom[0]
        Jcom_dot_v = d.acom[0].copy()

        out = {
            "q": q, "v": v, "tau": tau, "M": M, "C": C, "g": g, "vdot_aba": vdot,
            "com": com, "J_com": Jcom, "frames": frames,
        }
        self.check_finite_differences(q, v, out, Jcom_dot_v)
        return out

    # --- independent finite-difference checks of the conventions ---------------

    def q_of_t(self, q, v, t):
        """Configuration after time t moving with OUR velocity v (first order), in OUR q."""
        qn = q.copy()
        for jid, kind, iq, iv in self.layout:
            if kind == "freeflyer":
                w, lin = v[iv:iv + 3], v[iv + 3:iv + 6]
                quat = pin.Quaternion(*q[iq:iq + 4])  # (w, x, y, z)
                dR = pin.exp3(w * t)  # world-frame angular velocity: R <- exp(w t) R
                Rn = dR @ quat.toRotationMatrix()
                qn_ = pin.Quaternion(Rn)
                qn[iq:iq + 4] = [qn_.w, qn_.x, qn_.y, qn_.z]
                qn[iq + 4:iq + 7] = q[iq + 4:iq + 7] + lin * t
            else:
                qn[iq] = q[iq] + v[iv] * t
        return qn

    def kin(self, q):
        m, d = self.model, self.data
        qp = self.q_to_pin(q)
        pin.forwardKinematics(m, d, qp)
        pin.computeJointJacobians(m, d, qp)
        pin.updateFramePlacements(m, d)
        T = self.T(q)
        res = {}
        for fname, fid in self.frame_ids.items():
            Jp = pin.getFrameJacobian(m, d, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            res[fname] = (d.oMf[fid].translation.copy(), d.oMf[fid].rotation.copy(),
                          np.vstack([Jp[3:6], Jp[0:3]]) @ T)
        com = pin.centerOfMass(m, d, qp, False).copy()
        Jcom = pin.jacobianCenterOfMass(m, d, qp, False).copy() @ T
        return res, com, Jcom

    def check_finite_differences(self, q, v, out, Jcom_dot_v):
        h = 1e-6
        qp_, qm_ = self.q_of_t(q, v, h), self.q_of_t(q, v, -h)
        kp, cp, Jcp = self.kin(qp_)
        km, cm, Jcm = self.kin(qm_)
        for fname, fr in out["frames"].items():
            pP, RP, JP = kp[fname]
            pM, RM, JM = km[fname]
            lin = (pP - pM) / (2 * h)
            ang = pin.log3(RP @ RM.T) / (2 * h)
            tw = fr["J"] @ v
            check(np.concatenate([ang, lin]), tw, 1e-6 * (1 + np.abs(tw).max()), "FD J v " + fname)
            jd = (JP @ v - JM @ v) / (2 * h)
            check(jd, fr["Jdot_v"], 2e-5 * (1 + np.abs(jd).max()), "FD Jdot v " + fname)
        check((cp - cm) / (2 * h), out["J_com"] @ v, 1e-6, "FD J_com v")
        check((Jcp @ v - Jcm @ v) / (2 * h), Jcom_dot_v, 2e-5, "FD J_com_dot v")


def check(a, b, tol, what):
    err = float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) if np.size(a) else 0.0
    if not err <= tol:
        raise AssertionError("%s: max abs error %.3e > %.1e" % (what, err, tol))


def check_armature_honoured(robot):
    """crba diagonal, rnea and aba all include model.armature in this Pinocchio build."""
    m = robot.model
    arm = m.armature.copy()
    if not np.any(arm):
        return
    rng = np.random.default_rng(1)
    qp = robot.q_to_pin(robot.random_state(rng)[0])
    vp, ap = rng.uniform(-1, 1, m.nv), rng.uniform(-1, 1, m.nv)
    d = m.createData()
    M1 = pin.crba(m, d, qp).copy()
    t1 = pin.rnea(m, d, qp, vp, ap).copy()
    check(pin.aba(m, d, qp, vp, t1), ap, 1e-9, "aba(rnea(a)) == a with armature")
    m.armature = np.zeros(m.nv)
    d0 = m.createData()
    M0 = pin.crba(m, d0, qp).copy()
    t0 = pin.rnea(m, d0, qp, vp, ap).copy()
    m.armature = arm
    check(np.diag(M1) - np.diag(M0), arm, 1e-12, "crba diagonal includes armature")
    check(t1 - t0, arm * ap, 1e-12, "rnea includes armature * a")


def check_unbounded_convention(robot):
    """Pinocchio's unbounded revolute [cos t, sin t] equals a plain angle t."""
    m = robot.model
    for jid, kind, _, _ in robot.layout:
        if kind != "unbounded":
            continue
        jm = m.joints[jid]
        for t in (0.3, -2.0, 3.0):
            qp = pin.neutral(m)
            qp[jm.idx_q:jm.idx_q + 2] = [math.cos(t), math.sin(t)]
            d = m.createData()
            pin.forwardKinematics(m, d, qp)
            axis = {"X": [1.0, 0, 0], "Y": [0, 1.0, 0], "Z": [0, 0, 1.0]}[jm.shortname()[-1]]
            expected = (d.oMi[m.parents[jid]].rotation @ m.jointPlacements[jid].rotation
                        @ pin.exp3(t * np.array(axis)))
            check(d.oMi[jid].rotation, expected, 1e-12, "unbounded joint [cos t, sin t] == angle t")


def tolist(x):
    if isinstance(x, dict):
        return {k: tolist(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def main():
    os.makedirs(OUT_DIR, exist_ok=True)
    summary = []
    for spec in ROBOTS:
        # One independent, fixed stream per robot (so robots can be added/removed freely).
        robot_seed = [SEED, zlib.crc32(spec["key"].encode())]
        rng = np.random.default_rng(robot_seed)
        robot = Robot(spec)
        robot.check_rng = np.random.default_rng([SEED + 1] + robot_seed[1:])
        check_armature_honoured(robot)
        check_unbounded_convention(robot)
        m = robot.model
        total_mass = float(sum(inert.mass for inert in m.inertias))
        states = [robot.zero_state()] + [robot.random_state(rng) for _ in range(N_RANDOM)]
        evaluated = [tolist(robot.evaluate(*s)) for s in states]
        doc = {
            "generator": GENERATOR,
            "pinocchio_version": pin.__version__,
            "urdf": spec["urdf"],
            "base": "floating" if spec["floating"] else "fixed",
            "gravity": GRAVITY.tolist(),
            "armature": robot.armature,
            "q_names": robot.q_names,
            "v_names": robot.v_names,
            "frame_names": robot.frame_names,
            "meta": {
                "total_mass": total_mass,
                "nq": robot.nq,
                "nv": robot.nv,
                "pinocchio_nq": m.nq,
                "pinocchio_nv": m.nv,
                "num_states": len(evaluated),
                "seed": robot_seed,
                "numpy_version": np.__version__,
                "vdot_aba": "numpy.linalg.solve(M, tau - C) in our coordinates; "
                            "asserted equal (1e-9) to pinocchio.aba mapped to our coordinates",
                "first_state": "zero configuration (identity quaternion, base at (0,0,1) if floating), v = 0, tau = 0",
                "tau_range": [-TAU_RANGE, TAU_RANGE],
                "v_range": [-V_RANGE, V_RANGE],
            },
            "states": evaluated,
        }
        text = json.dumps(doc, separators=(",", ":")) + "\n"
        assert len(text) < 2 * 1024 * 1024, len(text)
        summary.append((spec["key"], robot.nq, robot.nv, len(evaluated), total_mass, len(text), text))
    # Write only once every robot has passed every check.
    for key, _, _, _, _, _, text in summary:
        with open(os.path.join(OUT_DIR, key + ".json"), "w") as f:
            f.write(text)
    for key, nq, nv, n, mass, size, _ in summary:
        print("%-10s nq=%2d nv=%2d states=%d mass=%.4f kg  %d bytes" % (key, nq, nv, n, mass, size))
    print("pinocchio", pin.__version__, "-> all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
