#!/usr/bin/env python3
"""The same free-space positioning stack through `spg` and through mink, on the same URDF, both
driving the same MuJoCo robot under joint impedance.

    pip install ./crates/spg-py mujoco mink matplotlib
    python3 crates/spg-py/examples/mink_side_by_side.py [--seconds 6] [--plot side_by_side.png]

The robot is the LBR-IV of `assets/lbr4/lbr4.urdf` in MuJoCo (`lbr4_mujoco.py`: the joints are
spring-dampers around `qpos_spring`, K = 200 Nm/rad, D from ζ = 0.7), without a table. The task:
the tool tip through three Cartesian waypoints and back (piecewise linear in time), the tool's
orientation held, a posture below. Each controller turns it into a set-point q_v every 2 ms:

- `spg`: levels orientation, position, posture (strict priorities), joint position, velocity and
  acceleration limits, the energy tank; it reads MuJoCo's q and q̇.
- mink: one weighted QP (`solve_ik`, daqp) of a frame task (position and orientation) and a
  posture task under configuration and velocity limits; its velocity is integrated into q_v
  (mink's own configuration, as mink is used to drive a position- or impedance-controlled arm).

Printed: the physical tip's position error against the waypoint path (RMS, max) and the cost of
a controller call, for both; plotted: the error over time.
"""

import argparse
import json
import pathlib
import time

import mink
import mujoco
import numpy as np

import spg
from lbr4_mujoco import Q0, URDF, model, velocity_limits

# Start 3 cm higher than the pressing pose, in free space.
START = [0.0, 0.40, 0.0, -1.85, 0.0, 0.8416, 0.0]
TIMES = [0.0, 0.5, 2.0, 3.5, 5.0]
OFFSETS = [[0, 0, 0], [0, 0, 0], [0.0, 0.12, 0.06], [-0.06, -0.10, 0.12], [0, 0, 0]]


def tip_start(m):
    data = mujoco.MjData(m)
    data.qpos[:] = START
    mujoco.mj_forward(m, data)
    return data.body("tool_tip").xpos.copy(), data.body("tool_tip").xquat.copy()


def path(p0):
    points = [list(p0 + np.array(o)) for o in OFFSETS]
    return points, lambda t: np.array([np.interp(t, TIMES, [p[i] for p in points]) for i in range(3)])


def spg_generator(points):
    return spg.SetPointGenerator(
        URDF, q0=START, stiffness=200.0, damping_ratio=0.7, acceleration_limit=20.0, dt=0.002,
        stack=[
            {"name": "orientation", "tasks": [{
                "name": "orientation", "type": "cartesian_pose", "axes": ["rx", "ry", "rz"],
                "target": [0.0, 0.0, 0.0], "gain": 10.0}]},
            {"name": "position", "tasks": [{
                "name": "position", "type": "cartesian_pose", "axes": ["x", "y", "z"],
                "target": {"waypoints": {"times": TIMES, "points": points}}, "gain": 10.0}]},
            {"name": "posture", "tasks": [{
                "name": "posture", "type": "joint_position", "target": Q0, "gain": 0.5}]},
        ],
    )


class Mink:
    """mink's differential IK as a set-point generator: `step(t)` returns q_v."""

    def __init__(self, m, target_at, quat, dt):
        self.configuration = mink.Configuration(m, q=np.array(START))
        self.frame = mink.FrameTask("tool_tip", "body", position_cost=1.0, orientation_cost=1.0,
                                    gain=1.0, lm_damping=1e-6)
        self.posture = mink.PostureTask(m, cost=1e-2)
        self.posture.set_target(np.array(Q0))
        self.limits = [mink.ConfigurationLimit(m), mink.VelocityLimit(m, velocity_limits())]
        self.target_at, self.rotation, self.dt = target_at, mink.SO3(quat), dt

    def step(self, t):
        target = mink.SE3.from_rotation_and_translation(self.rotation, self.target_at(t))
        self.frame.set_target(target)
        v = mink.solve_ik(self.configuration, [self.frame, self.posture], self.dt, "daqp",
                          limits=self.limits)
        self.configuration.integrate_inplace(v, self.dt)
        return self.configuration.q


def drive(name, m, controller, target_at, seconds, dt):
    data = mujoco.MjData(m)
    data.qpos[:] = START
    m.qpos_spring[:] = START
    mujoco.mj_forward(m, data)
    per_period = round(dt / m.opt.timestep)
    errors, cost = [], 0.0
    steps = round(seconds / dt)
    for k in range(steps):
        t = k * dt
        start = time.perf_counter()
        q_v = controller(t, data)
        cost += time.perf_counter() - start
        m.qpos_spring[:] = q_v
        mujoco.mj_step(m, data, nstep=per_period)
        errors.append(np.linalg.norm(data.body("tool_tip").xpos - target_at(t + dt)))
    errors = np.array(errors)
    return {
        "controller": name,
        "tip_error_rms_mm": float(1e3 * np.sqrt(np.mean(errors**2))),
        "tip_error_max_mm": float(1e3 * errors.max()),
        "call_us": float(1e6 * cost / steps),
    }, errors


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--plot", type=pathlib.Path, default=pathlib.Path("side_by_side.png"))
    parser.add_argument("--no-plot", action="store_true")
    args = parser.parse_args()
    gen0 = spg_generator([[0.0, 0.0, 0.0]] * len(TIMES))
    m = model(gen0)
    p0, quat = tip_start(m)
    points, target_at = path(p0)
    gen = spg_generator(points)
    dt = gen.dt
    spg_result, spg_errors = drive(
        "spg", m, lambda t, data: gen.step(t, data.qpos, data.qvel), target_at, args.seconds, dt)
    ik = Mink(model(gen), target_at, quat, dt)
    mink_result, mink_errors = drive(
        "mink", model(gen), lambda t, data: ik.step(t), target_at, args.seconds, dt)
    for r in (spg_result, mink_result):
        print(f"{r['controller']:>5}: tip error RMS {r['tip_error_rms_mm']:.2f} mm, "
              f"max {r['tip_error_max_mm']:.2f} mm; {r['call_us']:.0f} us per call")
    if not args.no_plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        t = np.arange(len(spg_errors)) * dt
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(t, 1e3 * spg_errors, label="spg (hierarchical, tank, joint limits)")
        ax.plot(t, 1e3 * mink_errors, label="mink solve_ik (daqp)", alpha=0.8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("physical tip error (mm)")
        ax.set_title("Same waypoints, same URDF, same MuJoCo impedance-controlled LBR-IV")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"wrote {args.plot}")
    print(json.dumps({"spg": spg_result, "mink": mink_result}))


if __name__ == "__main__":
    main()
