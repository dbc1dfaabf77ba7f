#!/usr/bin/env python3
"""Rigid-body oracle: writes robots/tests/fixtures/pinocchio_oracle.json.

For each URDF (the shipped robots and the reference arm/pendulum), Pinocchio's
buildModelFromUrdf, then at 25 random states (q, v, τ): the mass matrix (crba, lower triangle
filled), the nonlinear effects C(q, v)v + g(q) (nonLinearEffects) and forward dynamics (aba).
Joint order and names come from Pinocchio; continuous joints (nq = 2 in Pinocchio) are
converted from kle3's angle q to (cos q, sin q). The Rust tests compare to 1e-9 relative.

Usage: python3 tools/oracles/rigid_body_oracle.py   (creates tools/oracles/.venv on first use)
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _venv  # noqa: E402

_venv.ensure("requirements-rbd.txt")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

ROOT = os.path.abspath(os.path.join(_venv.HERE, "..", ".."))
OUT = os.path.join(ROOT, "robots", "tests", "fixtures", "pinocchio_oracle.json")
URDFS = {
    "cart_double_pendulum": "robots/urdf/cart_double_pendulum.urdf",
    "half_cheetah": "robots/urdf/half_cheetah.urdf",
    "panda": "robots/tests/fixtures/urdf/panda.urdf",
    "double_pendulum": "robots/tests/fixtures/urdf/double_pendulum.urdf",
}
# Real robots from example-robot-data (BSD-3-Clause, robots/tests/fixtures/urdf/real/LICENSE.example-robot-data),
# fixed base as Pinocchio's buildModelFromUrdf gives them; fewer states (their matrices are large).
REAL = ["a1", "allegro_right_hand", "baxter", "finger_edu", "icub_reduced", "kinova", "romeo_small",
        "solo12", "talos_left_arm", "tiago_no_hand", "ur5_robot", "z1"]
for _r in REAL:
    URDFS["real_" + _r] = f"robots/tests/fixtures/urdf/real/{_r}.urdf"
SEED = 20261215


def pin_q(model, angles):
    q = np.zeros(model.nq)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        a = angles[jm.idx_v]
        if jm.nq == 2:
            q[jm.idx_q:jm.idx_q + 2] = [np.cos(a), np.sin(a)]
        else:
            q[jm.idx_q] = a
    return q


def quadrotor(rng):
    """The quadrotor URDF on a free-flyer root: body-frame accelerations under random wrenches."""
    rel = "robots/urdf/quadrotor.urdf"
    model = pin.buildModelFromUrdf(os.path.join(ROOT, rel), pin.JointModelFreeFlyer())
    data = model.createData()
    states = []
    for _ in range(25):
        quat = pin.Quaternion(rng.standard_normal(4)).normalized()  # (x, y, z, w) coefficients
        p = rng.uniform(-1, 1, 3)
        q = np.concatenate([p, quat.coeffs()])
        v = rng.uniform(-2, 2, 6)  # (linear, angular), local frame
        force = rng.uniform(-5, 5, 3)
        torque = rng.uniform(-0.5, 0.5, 3)
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        fext[1] = pin.Force(force, torque)
        a = pin.aba(model, data, q, v, np.zeros(6), fext)
        states.append({"quat_xyzw": quat.coeffs().tolist(), "p": p.tolist(), "v": v[:3].tolist(), "w": v[3:].tolist(),
                       "force": force.tolist(), "torque": torque.tolist(), "vdot": a[:3].tolist(), "wdot": a[3:].tolist()})
    return {"urdf": rel, "states": states}


def main():
    rng = np.random.default_rng(SEED)
    robots = {}
    for name, rel in URDFS.items():
        model = pin.buildModelFromUrdf(os.path.join(ROOT, rel))
        data = model.createData()
        states = []
        for _ in range(5 if name.startswith("real_") else 25):
            angles = rng.uniform(-1.5, 1.5, model.nv)
            v = rng.uniform(-2.0, 2.0, model.nv)
            tau = rng.uniform(-5.0, 5.0, model.nv)
            q = pin_q(model, angles)
            m = pin.crba(model, data, q)
            m = np.triu(m) + np.triu(m, 1).T
            nle = pin.nonLinearEffects(model, data, q, v)
            a = pin.aba(model, data, q, v, tau)
            states.append({"q": angles.tolist(), "v": v.tolist(), "tau": tau.tolist(),
                           "M": m.tolist(), "nle": nle.tolist(), "aba": a.tolist()})
        robots[name] = {"urdf": rel, "joint_names": [model.names[j] for j in range(1, model.njoints)],
                        "nv": model.nv, "states": states}
    robots["quadrotor_free_flyer"] = quadrotor(rng)
    meta = {"generator": "tools/oracles/rigid_body_oracle.py", "seed": SEED, "pinocchio": pin.__version__}
    with open(OUT, "w") as f:
        json.dump({"meta": meta, "robots": robots}, f)
    print(f"wrote {len(robots)} robots to {os.path.relpath(OUT, ROOT)}")


if __name__ == "__main__":
    main()
