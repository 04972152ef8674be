#!/usr/bin/env python3
"""A simulated ROS 2 robot for the workbench's tests, speaking only DDS (Eclipse Cyclone DDS,
`cyclonedds` from PyPI) with ROS 2's names and types — no code of the workbench on its side.

The workbench's FR3 in MuJoCo (`assets/fr3/fr3_mjcf.py`, optionally with a table, its drives
the `franka` preset's or, with `--preset FILE`, a preset file's), gravity
compensated, as a ros2_control robot with a joint-impedance controller would be: it publishes
`sensor_msgs/JointState` on `joint_states` at `--rate` Hz (stamped with its simulated time), and
applies the last `std_msgs/Float64MultiArray` set-point received on `--command` through
τ = K(q_v − q) − D q̇ at every 1 ms physics step, K and D from `--gains` where they arrive (2 × 7
values, stiffness then damping) and its own defaults before. It runs in wall-clock real time
and logs the true contact force on the table to `--contacts` (`time,fx,fy,fz`, N, base axes)
and every received set-point to `--commands` (`time,q_v…`).

Faults for the tests: `--order reversed` publishes the joints in reverse order; `--rename
joint4=elbow` publishes another name; `--no-velocity` publishes empty velocities; `--silent-after
S` stops publishing joint states after S seconds of simulated time (the process lives on;
`--silent-mark FILE` is created then); `--late-every N [--late-ms MS] [--late-after S]` withholds every
N-th joint state (from S seconds on) and those due within MS ms (30) after it, so that the next
comes late; `--frozen-after S`
keeps publishing them from then on, with
the stamp of S (a clock that stopped). `--view-log FILE` logs what the SPG's view topics
(`spg/h_s`, `spg/h_s_band`, `spg/task_errors`, `spg/tank_energy`, `spg/phase`, `spg/set_point`) bring:
`topic,values…` per message.

Usage: robot.py [--domain D] [--namespace NS] [--rate HZ] [--q0 Q1,…,Q7] [--table X Y Z SX SY SZ
       [--friction MU] [--surface K C]] [--preset FILE] [--contacts FILE] [--commands FILE] [faults]
"""

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
from ros2_msgs import (Float64MultiArray, Header, JointState, String, Time, WrenchStamped,  # noqa: E402
                       dds_topic, qos)

URDF = os.path.join(ROOT, "assets", "fr3", "fr3.urdf")
# A stiff, damped default impedance until the SPG's gains arrive (N m/rad, N m s/rad).
DEFAULT_K = 200.0
DEFAULT_D = 20.0


def urdf_joints():
    """The URDF's movable joints, in its order, with their effort limits."""
    robot = ET.parse(URDF).getroot()
    joints = [j for j in robot.findall("joint") if j.get("type") in ("revolute", "continuous")]
    return [j.get("name") for j in joints], np.array([float(j.find("limit").get("effort")) for j in joints])


def model(table, friction, surface=None, preset=None):
    work = tempfile.mkdtemp(prefix="spg-ros2-robot-")
    path = os.path.join(work, "fr3.xml")
    cmd = [sys.executable, os.path.join(ROOT, "assets", "fr3", "fr3_mjcf.py"), path]
    if table:
        cmd += ["--table", *map(str, table), "--friction", str(friction)]
        if surface:
            cmd += ["--surface", *map(str, surface)]
    if preset:
        cmd += ["--preset", preset]
    subprocess.run(cmd, check=True)
    spec = mujoco.MjSpec.from_file(path)
    for body in spec.bodies:
        body.gravcomp = 1.0
    spec.option.timestep = 0.001
    return spec.compile()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--namespace", default="/")
    p.add_argument("--joint-states", default="joint_states")
    p.add_argument("--command", default="forward_position_controller/commands")
    p.add_argument("--gains", default="spg_impedance/gains")
    p.add_argument("--rate", type=float, default=500.0)
    p.add_argument("--q0", default="0,-0.785398,0,-2.356194,0,1.570796,0.785398")
    p.add_argument("--table", type=float, nargs=6)
    p.add_argument("--friction", type=float, default=0.3)
    p.add_argument("--surface", type=float, nargs=2, metavar=("K", "C"),
                   help="the table's stiffness (N/m) and damping (N s/m); default: the engine contact")
    p.add_argument("--preset", help="the arm's drives: a preset file (default: franka)")
    p.add_argument("--contacts")
    p.add_argument("--commands")
    p.add_argument("--order", choices=["urdf", "reversed"], default="urdf")
    p.add_argument("--rename", action="append", default=[])
    p.add_argument("--no-velocity", action="store_true")
    p.add_argument("--silent-after", type=float)
    p.add_argument("--silent-mark")
    p.add_argument("--frozen-after", type=float)
    # Every N-th joint state is withheld for MS ms of the robot's time (the states due in that
    # window too): the first one after it comes late, its stamp that much further on.
    p.add_argument("--late-every", type=int)
    p.add_argument("--late-ms", type=float, default=30.0)
    p.add_argument("--late-after", type=float, default=0.0)
    p.add_argument("--view-log")
    args = p.parse_args()

    names, effort = urdf_joints()
    published = list(names)
    for r in args.rename:
        old, new = r.split("=")
        published[names.index(old)] = new
    order = list(range(len(names)))[::-1] if args.order == "reversed" else list(range(len(names)))

    m = model(args.table, args.friction, args.surface, args.preset)
    d = mujoco.MjData(m)
    n = len(names)
    assert m.nv == n, (m.nv, n)
    d.qpos[:] = [float(v) for v in args.q0.split(",")]
    mujoco.mj_forward(m, d)
    table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")

    dp = DomainParticipant(args.domain)
    state_writer = DataWriter(dp, Topic(dp, dds_topic(args.namespace, args.joint_states), JointState),
                              qos=qos(reliable=True, depth=10))
    command_reader = DataReader(dp, Topic(dp, dds_topic(args.namespace, args.command), Float64MultiArray),
                                qos=qos(reliable=False, depth=10))
    gains_reader = DataReader(dp, Topic(dp, dds_topic(args.namespace, args.gains), Float64MultiArray),
                              qos=qos(reliable=True, depth=1, transient_local=True))

    view = []
    if args.view_log:
        for name, cls, latched in [("h_s", WrenchStamped, False), ("h_s_band", WrenchStamped, False),
                                   ("task_errors", Float64MultiArray, False),
                                   ("tank_energy", Float64MultiArray, False), ("phase", String, True),
                                   ("set_point", Float64MultiArray, False)]:
            topic = Topic(dp, dds_topic(args.namespace, f"spg/{name}"), cls)
            view.append((name, DataReader(dp, topic, qos=qos(reliable=latched, depth=100, transient_local=latched))))
    view_log = open(args.view_log, "w", buffering=1 << 16) if args.view_log else None

    contacts = open(args.contacts, "w", buffering=1 << 16) if args.contacts else None
    if contacts:
        contacts.write("time,fx,fy,fz\n")
    commands = open(args.commands, "w", buffering=1 << 16) if args.commands else None
    if commands:
        commands.write("time," + ",".join(f"q_v{i + 1}" for i in range(n)) + "\n")

    running = [True]

    def stop(*_):
        running[0] = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)

    K, D = np.full(n, DEFAULT_K), np.full(n, DEFAULT_D)
    q_v = d.qpos.copy()
    force6 = np.zeros(6)
    per_state = max(1, round(1.0 / (args.rate * m.opt.timestep)))
    step = 0
    published_states = 0
    withheld_until = -1.0
    started = time.perf_counter()
    print(f"robot: {n} joints on domain {args.domain}, {dds_topic(args.namespace, args.joint_states)} "
          f"at {args.rate:g} Hz", flush=True)
    while running[0]:
        silent = args.silent_after is not None and d.time >= args.silent_after
        frozen = args.frozen_after is not None and d.time >= args.frozen_after
        if silent and args.silent_mark and not os.path.exists(args.silent_mark):
            open(args.silent_mark, "w").close()
        due = step % per_state == 0 and not silent
        if due and args.late_every and d.time >= args.late_after:
            if withheld_until < 0 and published_states % args.late_every == args.late_every - 1:
                withheld_until = d.time + args.late_ms * 1e-3
            if withheld_until >= 0:
                if d.time < withheld_until:
                    due = False
                else:
                    # The first state after the window: late.
                    withheld_until = -1.0
        if due:
            published_states += 1
            ns = round((args.frozen_after if frozen else d.time) * 1e9)
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            state_writer.write(JointState(
                header=Header(stamp=stamp, frame_id=""),
                name=[published[i] for i in order],
                position=[float(d.qpos[i]) for i in order],
                velocity=[] if args.no_velocity else [float(d.qvel[i]) for i in order],
                effort=[]))
        # A writer that goes away sends an invalid sample (its instance's state): skipped.
        for g in gains_reader.take(N=10):
            if isinstance(g, Float64MultiArray) and len(g.data) == 2 * n:
                K, D = np.array(g.data[:n]), np.array(g.data[n:])
        for c in command_reader.take(N=100):
            if isinstance(c, Float64MultiArray) and len(c.data) == n and all(np.isfinite(c.data)):
                q_v = np.array(c.data)
                if commands:
                    commands.write(f"{d.time:.6f}," + ",".join(f"{v:.9f}" for v in q_v) + "\n")
        if view_log and step % 10 == 0:
            for name, reader in view:
                for v in reader.take(N=100):
                    if not hasattr(v, "layout") and not hasattr(v, "data") and not hasattr(v, "wrench"):
                        continue
                    if name in ("h_s", "h_s_band"):
                        f, t = v.wrench.force, v.wrench.torque
                        values = [v.header.stamp.sec + 1e-9 * v.header.stamp.nanosec, f.x, f.y, f.z, t.x, t.y, t.z]
                        view_log.write(f"{name},{v.header.frame_id}," + ",".join(map(str, values)) + "\n")
                    elif name == "phase":
                        view_log.write(f"{name},{v.data}\n")
                    else:
                        label = (v.layout.dim[0].label if v.layout.dim else "").replace(",", ";")
                        view_log.write(f"{name},{label}," + ",".join(map(str, v.data)) + "\n")
        tau = np.clip(K * (q_v - d.qpos) - D * d.qvel, -effort, effort)
        d.qfrc_applied[:] = tau
        mujoco.mj_step(m, d)
        step += 1
        if contacts and table >= 0:
            total = np.zeros(3)
            for i in range(d.ncon):
                c = d.contact[i]
                if table not in (c.geom1, c.geom2):
                    continue
                mujoco.mj_contactForce(m, d, i, force6)
                on_geom2 = c.frame.reshape(3, 3).T @ force6[:3]
                total += on_geom2 if c.geom2 == table else -on_geom2
            contacts.write(f"{d.time:.6f},{total[0]:.6f},{total[1]:.6f},{total[2]:.6f}\n")
        # Wall-clock real time: sleep until this step's time is due. A step that ran late (the
        # machine was busy) moves the schedule instead of bursting steps to catch up, as a real
        # robot's clock would not run fast after a stall: the simulated time then runs behind
        # the wall clock.
        ahead = started + d.time - time.perf_counter()
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -0.002:
            started -= ahead
    for f in (contacts, commands, view_log):
        if f:
            f.close()


if __name__ == "__main__":
    main()
