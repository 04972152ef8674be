#!/usr/bin/env python3
"""What a set-point costs from Python: `spg.SetPointGenerator.step` against the same step inside
Rust (the binding's overhead) and against mink's `solve_ik` (daqp) on the same URDF and a
comparable stack, all in one process, one after the other.

    pip install ./crates/spg-py mujoco mink
    python3 benches/python/step_cost.py [--calls 20000]

The stack, on the LBR-IV of `assets/lbr4/lbr4.urdf`: the tool's orientation held, its tip moved
to a point 5 cm away, a posture below — for spg three strict levels plus its joint limits and
tank (`crates/spg-py/examples/mink_side_by_side.py`'s stack); for mink a frame task (position
and orientation) and a posture task under configuration and velocity limits. Both run in a
kinematic loop (the measured q is the last set-point), so every call solves a moving problem.

- `spg.step from Python`: wall time of the call, less the cost of the two clock reads around it;
- `inside Rust`: the step's own wall time as the SPG measures it (`step_seconds`) over the same
  calls — the difference is the binding's overhead (argument conversion, GIL release and
  re-acquisition, the returned array);
- `mink.solve_ik`: wall time of `solve_ik` plus `integrate_inplace`.
Medians and means over the calls; one run, printed as a Markdown table.
"""

import argparse
import pathlib
from importlib import metadata
import statistics
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "crates" / "spg-py" / "examples"))

import mink  # noqa: E402
import mujoco  # noqa: E402

import spg  # noqa: E402
from lbr4_mujoco import Q0, model, velocity_limits  # noqa: E402
from mink_side_by_side import START, TIMES, spg_generator  # noqa: E402

OFFSET = np.array([0.0, 0.05, 0.0])


def clock_pair():
    """The cost of the two perf_counter reads around a timed call (median of many)."""
    samples = []
    for _ in range(20000):
        a = time.perf_counter()
        b = time.perf_counter()
        samples.append(b - a)
    return statistics.median(samples)


def spg_calls(calls, target):
    # The example's stack, its waypoints all at the one target.
    gen = spg_generator([list(target)] * len(TIMES))
    q = np.array(START)
    qdot = np.zeros(7)
    python, rust = [], []
    for k in range(calls):
        a = time.perf_counter()
        q_v = gen.step(k * 0.002, q, qdot)
        b = time.perf_counter()
        python.append(b - a)
        rust.append(gen.step_seconds)
        qdot = (q_v - q) / 0.002
        q = q_v
    assert gen.report()["outcome"] == "Solved"
    return python, rust, gen


def mink_calls(calls, m, target, quat):
    configuration = mink.Configuration(m, q=np.array(START))
    frame = mink.FrameTask("tool_tip", "body", position_cost=1.0, orientation_cost=1.0,
                           gain=1.0, lm_damping=1e-6)
    frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(quat), target))
    posture = mink.PostureTask(m, cost=1e-2)
    posture.set_target(np.array(Q0))
    limits = [mink.ConfigurationLimit(m), mink.VelocityLimit(m, velocity_limits())]
    times = []
    for _ in range(calls):
        a = time.perf_counter()
        v = mink.solve_ik(configuration, [frame, posture], 0.002, "daqp", limits=limits)
        configuration.integrate_inplace(v, 0.002)
        b = time.perf_counter()
        times.append(b - a)
    return times


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000)
    args = parser.parse_args()
    pair = clock_pair()
    probe = spg_calls(10, np.zeros(3))[2]
    m = model(probe)
    data = mujoco.MjData(m)
    data.qpos[:] = START
    mujoco.mj_forward(m, data)
    target = data.body("tool_tip").xpos + OFFSET
    quat = data.body("tool_tip").xquat.copy()
    python, rust, _ = spg_calls(args.calls, target)
    python = [p - pair for p in python]
    ik = mink_calls(args.calls, m, target, quat)
    overhead = [p - r for p, r in zip(python, rust)]

    def us(v):
        return f"{1e6 * statistics.median(v):.2f} | {1e6 * statistics.fmean(v):.2f}"

    print(f"{args.calls} calls each; spg {spg.__version__}, mink {metadata.version('mink')}, "
          f"mujoco {mujoco.__version__}, Python {sys.version.split()[0]}")
    print()
    print("| call | median (µs) | mean (µs) |")
    print("|---|---|---|")
    print(f"| `spg.SetPointGenerator.step` from Python | {us(python)} |")
    print(f"| the same steps inside Rust (`step_seconds`) | {us(rust)} |")
    print(f"| binding overhead (difference, per call) | {us(overhead)} |")
    print(f"| `mink.solve_ik` (daqp) + integrate | {us(ik)} |")
    print()
    print(f"mink / spg from Python (medians): {statistics.median(ik) / statistics.median(python):.2f}x")


if __name__ == "__main__":
    main()
