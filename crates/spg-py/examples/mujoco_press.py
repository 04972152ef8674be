#!/usr/bin/env python3
"""The SPG inside someone else's simulator: spg-workbench's set-point generator driving a MuJoCo
model of the LBR-IV that presses 10 N on a table.

    pip install ./crates/spg-py mujoco matplotlib
    python3 crates/spg-py/examples/mujoco_press.py [--seconds 6] [--plot press.png]

The MuJoCo model is written here from the project's URDF (`assets/lbr4/lbr4.urdf`: links,
inertials, joint axes and limits, collision primitives; every body gravity compensated) with the
table of `scenes/press_release.toml`. MuJoCo applies the joint-impedance law itself: each joint's
spring-damper, `τ = K (q_v − q) − D q̇`, with K and D the generator's, is MuJoCo's passive joint
stiffness and damping around the spring reference `qpos_spring = q_v`. Every SPG period the
generator reads MuJoCo's q and q̇ and moves q_v; MuJoCo steps at 1 ms in between.

The stack is the paper's (torque limits, orientation, a 10 N wrench into the table, the tip's
place in the table plane, a posture), given as Python dicts in the scene format's shape. The
plot sets the SPG's static estimate h_s = J⁺ᵀ K (q_v − q) against the contact force MuJoCo
computes between the tool and the table; the last line printed is a JSON summary of the last
second (what the package's tests read).
"""

import argparse
import json
import pathlib

import mujoco
import numpy as np

import spg
from lbr4_mujoco import Q0, TABLE, URDF, force_on, model

FORCE = 10.0  # N, into the table

# Task frame of the wrench and the in-plane position: x = −z, y = y, z = x of the base.
DOWN = [0.0, 90.0, 0.0]
STACK = [
    {"name": "torque limits", "tasks": [{
        "name": "torque", "type": "joint_torque",
        "lower": [-50.0] * 7, "upper": [50.0] * 7, "gain": 20.0}]},
    {"name": "orientation", "tasks": [{
        "name": "orientation", "type": "cartesian_pose",
        "axes": ["rx", "ry", "rz"], "target": [0.0, 0.0, 0.0], "gain": 10.0}]},
    {"name": "force", "tasks": [{
        "name": "press", "type": "wrench", "task_frame_rpy_deg": DOWN,
        "axes": ["x"], "target": [FORCE], "gain": 20.0}]},
    {"name": "position", "tasks": [{
        "name": "position", "type": "cartesian_pose", "task_frame_rpy_deg": DOWN,
        "axes": ["y", "z"], "target": [0.0, 0.464810], "gain": 10.0}]},
    {"name": "posture", "tasks": [{
        "name": "posture", "type": "joint_position", "target": [0.0] * 7, "gain": 0.5}]},
]


def generator():
    """The SPG for the stack: K = 200 Nm/rad, D from ζ = 0.3, 500 Hz, the energy tank."""
    return spg.SetPointGenerator(
        URDF, q0=Q0, stiffness=200.0, damping_ratio=0.3, acceleration_limit=20.0,
        dt=0.002, rho=0.01, tank={"initial": 2.0, "max": 5.0, "shuffle_power": 0.05},
        stack=STACK,
    )


def run(seconds):
    gen = generator()
    m = model(gen, TABLE)
    data = mujoco.MjData(m)
    data.qpos[:] = Q0
    m.qpos_spring[:] = Q0
    mujoco.mj_forward(m, data)
    table = m.geom("table").id
    per_period = round(gen.dt / m.opt.timestep)
    rows = []
    for k in range(round(seconds / gen.dt)):
        t = k * gen.dt
        m.qpos_spring[:] = gen.step(t, data.qpos, data.qvel)
        # The contact force as the SPG period's mean over MuJoCo's steps.
        on_table = np.zeros(3)
        for _ in range(per_period):
            mujoco.mj_step(m, data)
            on_table += force_on(m, data, table) / per_period
        rows.append((t, *gen.h_s[:3], *on_table, gen.tank_energy.min()))
    return np.array(rows)


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = rows[:, 0]
    fig, (force, tank) = plt.subplots(2, 1, figsize=(9, 6), sharex=True,
                                      gridspec_kw={"height_ratios": [3, 1]})
    force.plot(t, -rows[:, 3], label="SPG estimate h_s (−z, into the table)")
    force.plot(t, -rows[:, 6], label="MuJoCo contact force (−z)", alpha=0.8)
    force.axhline(FORCE, color="k", lw=0.8, ls="--", label=f"target {FORCE:g} N")
    force.set_ylabel("force on the table (N)")
    force.legend(loc="lower right")
    force.set_title("spg.SetPointGenerator driving a MuJoCo LBR-IV (K = 200 Nm/rad, ζ = 0.3)")
    tank.plot(t, rows[:, 7])
    tank.set_ylabel("min tank energy (J)")
    tank.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--plot", type=pathlib.Path, default=pathlib.Path("mujoco_press.png"))
    parser.add_argument("--no-plot", action="store_true")
    args = parser.parse_args()
    rows = run(args.seconds)
    if not args.no_plot:
        plot(rows, args.plot)
        print(f"wrote {args.plot}")
    last = rows[rows[:, 0] >= rows[-1, 0] - 1.0]
    summary = {
        "seconds": args.seconds,
        "target_n": FORCE,
        "contact_fz_mean_n": float(-last[:, 6].mean()),
        "contact_fz_std_n": float(last[:, 6].std()),
        "h_s_fz_mean_n": float(-last[:, 3].mean()),
        "contact_in_plane_max_n": float(np.abs(last[:, 4:6]).max()),
        "min_tank_energy_j": float(rows[:, 7].min()),
        "mujoco": mujoco.__version__,
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
