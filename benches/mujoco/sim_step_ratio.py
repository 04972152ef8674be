#!/usr/bin/env python3
"""`sim_step/contact` against MuJoCo on the same scene, in one run: the ratio in one command.

    pip install mujoco          # 4.1 measured
    python3 benches/mujoco/sim_step_ratio.py [--steps N] [--rounds K] [--no-cargo]

The scene is the one `benches/sim_step.rs` steps: the LBR-IV of `assets/lbr4/lbr4.urdf`
(its links, inertials, joint axes and limits, collision primitives, read from the URDF by this
script), gravity compensated, every joint the IFC's spring-damper `K(q_v − q) − D q̇` with
K = 200 Nm/rad and D from ζ = 0.7 at the stretched arm (`D_i = 2ζ√(K M_ii(0))`, as the
workbench computes it), the tool pressed on a table (friction 0.3) and sliding: A2 and A4 bent
0.05 rad into the table, A1 swinging between ±0.15 rad at 0.1 rad/s. 1 ms steps. MuJoCo's set-point
(the joints' spring reference) is moved every 10 steps, `mj_step(nstep=10)` running the steps in
its own C loop; the Python side of that loop is timed on an empty model and printed (well under
a microsecond per step).

Each round times MuJoCo, then the Rust bench (`cargo bench --bench sim_step --
'sim_step/contact$'`, 3 s of measurement, its median parsed from criterion's output), then
MuJoCo again, one right after the other on the same machine, and sets the Rust step against the
mean of the two MuJoCo timings around it; five rounds by default, and the median of their
ratios.
"""

import argparse
import math
import os
import re
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "assets"))
from urdf_primitives import chain_mjcf  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
URDF = os.path.join(ROOT, "assets", "lbr4", "lbr4.urdf")
Q_DOWN = [0.0, 0.6, 0.0, -1.6, 0.0, 0.9416, 0.0]
STIFFNESS = 200.0
ZETA = 0.7


def build(table_top, tip_xy, joints_text):
    import mujoco  # noqa: F401

    x, y = tip_xy
    return f"""
<mujoco model="lbr4_contact">
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>
  <worldbody>
    <geom name="table" type="box" size="0.3 0.4 0.05" pos="{x} {y} {table_top - 0.05}"
          contype="0" conaffinity="1" condim="3" friction="0.3 0.005 0.0001"/>
{chr(10).join(joints_text)}
  </worldbody>
</mujoco>
"""


def mujoco_step_seconds(steps, chunk):
    import mujoco
    import numpy as np

    bodies, names = chain_mjcf(URDF)
    # The tip at Q_DOWN, for the table's place: from a model without the table.
    probe = mujoco.MjModel.from_xml_string(build(-10.0, (0.0, 0.0), bodies))
    data = mujoco.MjData(probe)
    data.qpos[:] = Q_DOWN
    mujoco.mj_forward(probe, data)
    tip = data.xpos[mujoco.mj_name2id(probe, mujoco.mjtObj.mjOBJ_BODY, "tool")].copy()
    tool = probe.body("tool")
    # The tool tip sits 0.1 m along the tool body's z axis (assets/lbr4/README.md, "Tool").
    rot = data.xmat[tool.id].reshape(3, 3)
    tip = tip + rot[:, 2] * 0.1
    # The inertia at q = 0 for the damping, as the workbench computes it.
    data.qpos[:] = 0.0
    mujoco.mj_forward(probe, data)
    full = np.zeros((probe.nv, probe.nv))
    mujoco.mj_fullM(probe, data, full)
    damping = [2 * ZETA * math.sqrt(STIFFNESS * full[i, i]) for i in range(probe.nv)]

    model = mujoco.MjModel.from_xml_string(build(tip[2] - 0.015, (tip[0], tip[1]), bodies))
    for i in range(model.njnt):
        model.jnt_stiffness[i] = STIFFNESS
        model.dof_damping[i] = damping[i]
    data = mujoco.MjData(model)
    data.qpos[:] = Q_DOWN
    q_v = list(Q_DOWN)
    q_v[1] += 0.05
    q_v[3] -= 0.05
    k = 0

    def swing():
        nonlocal k
        k += chunk
        phase = (k % 6000) * 1e-4
        return phase - 0.15 if phase < 0.3 else 0.45 - phase

    def advance(n):
        for _ in range(n // chunk):
            q_v[0] = swing()
            model.qpos_spring[:] = q_v
            mujoco.mj_step(model, data, nstep=chunk)

    advance(500)
    # In contact: the mean normal force over the next 100 steps (MuJoCo's contact, at its
    # default margin of 0, also comes and goes from step to step here).
    table = model.geom("table").id
    force = np.zeros(6)
    normal = 0.0
    for _ in range(100):
        mujoco.mj_step(model, data)
        for c in range(data.ncon):
            if table in (data.contact[c].geom1, data.contact[c].geom2):
                mujoco.mj_contactForce(model, data, c, force)
                normal += force[0] / 100
    assert normal > 1.0, f"the tool is not pressing on the table ({normal} N)"
    start = time.perf_counter()
    advance(steps)
    elapsed = time.perf_counter() - start
    # The chunked loop on a model with nothing to step: Python's share, and MuJoCo's fixed cost.
    empty = mujoco.MjModel.from_xml_string("<mujoco/>")
    empty_data = mujoco.MjData(empty)
    start = time.perf_counter()
    for _ in range(steps // chunk):
        empty.qpos_spring[:] = []
        mujoco.mj_step(empty, empty_data, nstep=chunk)
    overhead = time.perf_counter() - start
    return elapsed / steps, overhead / steps, normal, mujoco.__version__


def rust_step_seconds():
    out = subprocess.run(
        ["cargo", "bench", "--bench", "sim_step", "--", "sim_step/contact$",
         "--warm-up-time", "1", "--measurement-time", "3"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    m = re.search(r"sim_step/contact\s+time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]", out)
    if m is None:
        sys.exit("could not read criterion's median of sim_step/contact:\n" + out)
    value, unit = float(m.group(1)), m.group(2)
    return value * {"ns": 1e-9, "µs": 1e-6, "us": 1e-6, "ms": 1e-3}[unit]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200000,
                        help="MuJoCo steps timed in each half of a round")
    parser.add_argument(
        "--chunk", type=int, default=10, help="steps per set-point update (C loop length)"
    )
    parser.add_argument("--no-cargo", action="store_true", help="time MuJoCo only")
    parser.add_argument(
        "--rounds", type=int, default=5,
        help="MuJoCo, Rust, MuJoCo, this many times: the machine's load drifts between two "
             "timings, so each round sets the Rust step against the mean of the MuJoCo timings "
             "around it, and the rounds' ratios and their median are printed",
    )
    args = parser.parse_args()
    ratios = []
    for k in range(1 if args.no_cargo else max(1, args.rounds)):
        before, overhead, normal, version = mujoco_step_seconds(args.steps, args.chunk)
        rust = None if args.no_cargo else rust_step_seconds()
        after = mujoco_step_seconds(args.steps, args.chunk)[0] if rust is not None else before
        step = (before + after) / 2
        print(f"round {k + 1}: MuJoCo {version}: {step * 1e6:.2f} µs per 1 ms step "
              f"({before * 1e6:.2f} before, {after * 1e6:.2f} after), set-point moved every "
              f"{args.chunk} steps (the same loop on an empty model: {overhead * 1e6:.2f} µs per "
              f"step), pressing {normal:.1f} N on average after 0.5 s")
        if rust is not None:
            ratios.append(rust / step)
            print(f"round {k + 1}: sim_step/contact (criterion median): {rust * 1e6:.2f} µs; "
                  f"ratio {rust / step:.2f}x MuJoCo's step")
    if ratios:
        ratios.sort()
        print(f"ratio: {ratios[len(ratios) // 2]:.2f}x MuJoCo's step (median of {len(ratios)} "
              f"rounds: {', '.join(f'{r:.2f}' for r in ratios)})")


if __name__ == "__main__":
    main()
