#!/usr/bin/env python3
"""The fidelity matrix: the same stack on the same robot in every engine the workbench has.

    pip install ./crates/spg-py mujoco
    python3 benches/fidelity.py [--spg target/release/spg] [--franka-sim-python PY] [--out DIR]

Three cases, each with the robot's IFC preset (`assets/ifc/<preset>.toml`):

- Table I c (`scenes/table1_c.toml`, the LBR-IV, preset `lbr`): pressing 10 N on the table and
  sliding two circles past an obstacle;
- the FR3 press (`scenes/fr3/press_circle.toml`, preset `franka`): pressing 10 N and sliding a
  5 cm circle;
- the same on a foam pad (`scenes/fr3/press_foam.toml`: the `foam` surface, 2·10³ N/m).

Columns:

- **rapier, ideal**: the workbench with `[robot.ifc] preset = "ideal"` (the implicit spring, no
  drives, no friction);
- **rapier, preset**: the workbench with the scene's preset (its discrete, delayed law, rotor
  inertia, friction);
- **MuJoCo, preset**: the scene's generator (`spg.SetPointGenerator.from_scene`) driving a MuJoCo
  model written from the scene's URDF and obstacles (`assets/urdf_primitives.py`), with the
  preset's drives and friction (`assets/ifc_preset.py`, MuJoCo's `armature` and `frictionloss`)
  and the preset's law applied here: at its rate, from the state `delay_cycles` cycles old, the
  set-point `setpoint_latency` late, rate-limited and saturated at the URDF's effort limits;
  elliptic friction cone; the obstacles yield as the workbench's do (`obstacle_contact`: MuJoCo's
  contact time constant set to the one over which rapier's pulls a penetration out, and a force
  that sets in continuously over the last 0.1 mm before the surfaces touch);
- **franka-sim over FCI** (the FR3 only, needs franka-sim 1.1.7 in `--franka-sim-python`): `spg
  drive` against `tests/franka/sim_server.py`, the MJCF of `assets/fr3/fr3_mjcf.py` (the same
  preset's drives and friction) with libfranka's 1 kHz loop.

Rows, over the slide (from 1 s after the true normal force first exceeds 5 N to the end): the
share of physics steps on which the tool touched nothing (MuJoCo and franka-sim: every step of
the slide, which the script sees; the workbench: its summary's count over the periods that
began and ended in contact, `contact_lost_steps` of `contact_held_steps`), the true normal
force's mean and its largest std inside 0.5 s windows, the largest gap between the
SPG's static estimate h_s and the engine's contact force (normal component, 0.5 s means), the
in-plane position task's RMS error (whole run), the touchdown peak (largest 2 ms-mean normal
force in the first second of contact) and the tank's minimum. The last line printed is the
matrix as JSON; `--out DIR` also writes it there as `fidelity.json` and `fidelity.md`.
"""

import argparse
import json
import math
import os
import pathlib
import re
import socket
import subprocess
import sys
import tempfile
import time
import tomllib
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

import spg

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "assets"))
from ifc_preset import (  # noqa: E402
    CONTACT_OPTION, SURFACE_IMPRATIO, joint_parameters, obstacle_contact, preset as preset_keys,
    surface_contact, surface_solref)
from urdf_primitives import chain_mjcf  # noqa: E402

CASES = [
    {"key": "table1_c", "title": "Table I c (LBR-IV)", "scene": "scenes/table1_c.toml",
     "preset": "lbr", "fci": False},
    {"key": "fr3_press", "title": "FR3 press", "scene": "scenes/fr3/press_circle.toml",
     "preset": "franka", "fci": True},
    {"key": "fr3_press_foam", "title": "FR3 press on a foam pad",
     "scene": "scenes/fr3/press_foam.toml", "preset": "franka", "fci": True},
]
# The scene's task that places the tool in the table plane.
IN_PLANE_TASK = "position"
# The slide starts this long after the normal force first exceeds ONSET_N.
ONSET_N = 5.0
SETTLE_S = 1.0
WINDOW_S = 0.5
# A physics step whose tool-obstacle force is below this is one out of contact (N).
OUT_OF_CONTACT_N = 0.01


def scene_text(case, preset):
    """The case's scene text with its `[robot.ifc] preset` replaced."""
    text = (ROOT / case["scene"]).read_text()
    edited, n = re.subn(r'(?m)^preset = "[^"]*"', f'preset = "{preset}"', text)
    if n != 1:
        raise SystemExit(f"{case['scene']}: expected one `preset = ...` line, found {n}")
    return edited


def load_scene(case, preset):
    return spg.Scene.from_toml(scene_text(case, preset), str(ROOT / case["scene"]))


def windows(t, values, start, end, width=WINDOW_S):
    """`(mean, std, detrended std)` of `values` in consecutive `width`-second windows of
    `[start, end)`; the last is the std left once the window's straight-line fit is taken out
    (what a force varying slowly along the path adds to a window's std is gone from it, the
    stick-slip and chatter the std is there to see stay)."""
    out = []
    w = start
    while w + width <= end + 1e-9:
        inside = (t >= w) & (t < w + width)
        if np.count_nonzero(inside) > 2:
            x, y = t[inside], values[inside]
            residual = y - np.polyval(np.polyfit(x - w, y, 1), x - w)
            out.append((y.mean(), y.std(), residual.std()))
        w += width
    return out


def onset(t, normal):
    above = np.nonzero(normal > ONSET_N)[0]
    if above.size == 0:
        raise RuntimeError(f"the normal force never exceeded {ONSET_N} N")
    return t[above[0]]


def metrics(t, normal, t_h, h_normal, shift, in_plane_rms, tank_min, per_step=None):
    """The matrix's rows from the true normal force `normal` at `t` and the estimate's normal
    component `h_normal` at `t_h` (whose clock is `shift` behind the force's); forces in N,
    positive into the table. `per_step`, where the engine's every physics step is seen: its
    `(times, normal force)`, for the share of the slide's steps out of contact."""
    touch = onset(t, normal)
    start, end = touch + SETTLE_S, t[-1] - WINDOW_S
    sliding = (t >= start) & (t < end)
    force_windows = windows(t, normal, start, end)
    h_windows = windows(t_h + shift, h_normal, start, end)
    gaps = [abs(h[0] - f[0]) for h, f in zip(h_windows, force_windows)]
    std_at = max(range(len(force_windows)), key=lambda i: force_windows[i][1])
    # The touchdown peak over 2 ms means (the SPG period of both scenes).
    first = (t >= touch) & (t < touch + 1.0)
    bins = np.floor(t[first] / 0.002)
    peak = max(normal[first][bins == b].mean() for b in np.unique(bins))
    out_of_contact = None
    if per_step is not None:
        ts, fs = per_step
        during = (ts >= start) & (ts < end)
        out_of_contact = float(np.mean(np.abs(fs[during]) < OUT_OF_CONTACT_N) * 100.0)
    return {
        "out_of_contact_pct": out_of_contact,
        "normal_mean_n": float(normal[sliding].mean()),
        "normal_window_std_max_n": float(force_windows[std_at][1]),
        "normal_window_std_max_at_s": float(start + std_at * WINDOW_S),
        "normal_window_detrended_std_max_n": float(max(d for _, _, d in force_windows)),
        "h_s_gap_max_n": float(max(gaps)),
        "in_plane_rms_mm": float(in_plane_rms * 1e3),
        "touchdown_peak_n": float(peak),
        "tank_min_j": float(tank_min),
        "slide_s": float(end - start),
    }


def task_rms(summary, name):
    """The RMS over the task's rows of its RMS error (its error's RMS norm)."""
    task = next(t for t in summary["tasks"] if t["name"] == name)
    return math.sqrt(sum(e * e for e in task["rms_error"]))


def rapier(case, preset, out, duration=None):
    """A workbench run of the case on `preset` (in-process, through the Python package), for the
    scene's duration or `duration` (s)."""
    scene = load_scene(case, preset)
    folder = out / f"rapier-{case['key']}-{preset}"
    folder.mkdir(parents=True, exist_ok=True)
    summary = scene.run(duration=duration, out=str(folder), record=True)
    series = spg.read_series(str(folder / f"{scene.name}.rrd"))
    t, contact = series["/plots/contact_force"]
    t_h, h_s = series["/plots/h_s_base"]
    m = metrics(t, -contact[:, 2], t_h, -h_s[:, 2], 0.0, task_rms(summary, IN_PLANE_TASK),
                min(summary["min_tank_energy"]))
    # The workbench counts its physics steps without contact itself, over every SPG period
    # that began and ended in contact (the summary's `contact_lost_steps`).
    held, lost = summary["contact_held_steps"], summary["contact_lost_steps"]
    m["out_of_contact_pct"] = 100.0 * lost / held if held else None
    return m


# ---------------------------------------------------------------------------------------------
# MuJoCo in-process


def obstacle_geom(o, timestep):
    """An MJCF geom of one of the scene's obstacles (base coordinates = MuJoCo's world), yielding
    as the workbench's obstacles do at the physics step `timestep`: its surface's Kelvin–Voigt
    layer where it has one (`surface_contact`; `surface_solref` completes it once compiled), else
    the engine contact matched to rapier's (`obstacle_contact`)."""
    x, y, z = o["position"]
    qx, qy, qz, qw = o["quaternion"]
    if o["shape"] == "box":
        size = " ".join(str(s / 2) for s in o["size"])
        kind = "box"
    elif o["shape"] == "sphere":
        size, kind = str(o["radius"]), "sphere"
    elif o["shape"] in ("cylinder", "capsule"):
        size, kind = f"{o['radius']} {o['length'] / 2}", o["shape"]
    else:
        raise SystemExit(f"obstacle {o['name']}: shape {o['shape']} not modelled")
    attributes = surface_contact(o["surface"]) if o.get("surface") else obstacle_contact(timestep)
    contact = " ".join(f'{k}="{v}"' for k, v in attributes.items())
    return (f'<geom name="{o["name"]}" type="{kind}" size="{size}" pos="{x} {y} {z}" '
            f'quat="{qw} {qx} {qy} {qz}" contype="0" conaffinity="1" condim="3" '
            f'friction="{o["friction"]} 0.005 0.0001" {contact}/>')


def joint_limits(urdf, names, key):
    """The URDF's `<limit key=…>` of the joints `names`, in their order."""
    robot = ET.parse(urdf).getroot()
    value = {j.get("name"): float(j.find("limit").get(key))
             for j in robot.findall("joint") if j.find("limit") is not None}
    return np.array([value[n] for n in names])


# A joint faster than this many times its velocity limit is a runaway (as the workbench's robot
# stops with `joint_velocity_violation`).
RUNAWAY_FACTOR = 4.0


def mujoco_model(case, scene, gen, preset, rate_hz):
    """MuJoCo's model of the scene: its URDF's chain (gravity compensated) and obstacles, the
    preset's drives and friction, no passive spring (the law is applied as a joint torque).
    Returns the model, the joints' effort limits and their velocity limits."""
    with open(ROOT / case["scene"], "rb") as f:
        robot = tomllib.load(f)["robot"]
    urdf = (ROOT / case["scene"]).parent / robot["urdf"]
    friction = scene.obstacles[0]["friction"] if scene.obstacles else 0.3
    bodies, names = chain_mjcf(urdf, base=robot.get("base", "base_link"),
                               friction=f"{friction} 0.005 0.0001")
    assert names == gen.joint_names, (names, gen.joint_names)
    # The MuJoCo step is the preset's cycle, as the workbench's physics step is.
    geoms = "\n".join(obstacle_geom(o, 1.0 / rate_hz) for o in scene.obstacles)
    surfaced = [o for o in scene.obstacles if o.get("surface")]
    impratio = SURFACE_IMPRATIO if surfaced else CONTACT_OPTION["impratio"]
    body_lines = "\n".join(bodies)
    xml = f"""
<mujoco model="{scene.name}">
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
  <option timestep="{1.0 / rate_hz}" integrator="implicitfast" gravity="0 0 -9.81"
          cone="{CONTACT_OPTION['cone']}" impratio="{impratio}"/>
  <worldbody>
    {geoms}
{body_lines}
  </worldbody>
</mujoco>
"""
    m = mujoco.MjModel.from_xml_string(xml)
    for i, p in enumerate(joint_parameters(preset, m.nv)):
        m.dof_armature[i] = p["armature"]
        m.dof_frictionloss[i] = p["frictionloss"]
        m.dof_damping[i] = p["damping"]
    # The constants MuJoCo derives at compile time from the joints' inertia (the inverse weights
    # its contacts' softness is scaled by) again, now with the rotor inertia: without this the
    # contacts are those of an arm without its drives (softer: the FR3's wrist at 8153 against
    # 4.86, joint 7's inverse weight).
    mujoco.mj_setConst(m, mujoco.MjData(m))
    # The surfaces' layers in N/m for the tool's body, from the inverse weights just computed.
    for o in surfaced:
        m.geom_solref[m.geom(o["name"]).id] = surface_solref(o["surface"], m, tool_body(m, robot["tip"]))
    return m, joint_limits(urdf, names, "effort"), joint_limits(urdf, names, "velocity")


def tool_body(m, tip):
    """The body that carries the scene's tip link's collision geometry: the tip link's own body,
    or the nearest ancestor with geoms."""
    body = m.body(tip).id
    while body > 0 and not any(m.geom_bodyid == body):
        body = m.body_parentid[body]
    return body


def contact_force(m, data, obstacles):
    """The force the robot exerts on the obstacles (world axes, N)."""
    total = np.zeros(3)
    f = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.geom1 in obstacles:
            sign, other = -1.0, c.geom2
        elif c.geom2 in obstacles:
            sign, other = 1.0, c.geom1
        else:
            continue
        if other in obstacles:
            continue
        mujoco.mj_contactForce(m, data, i, f)
        total += sign * (c.frame.reshape(3, 3).T @ f[:3])
    return total


def in_plane_error(report, name):
    task = next(t for t in report["tasks"] if t["name"] == name)
    sigma, lower, upper = (np.asarray(task[k], dtype=float) for k in ("sigma", "lower", "upper"))
    return np.maximum(lower - sigma, 0.0) + np.minimum(upper - sigma, 0.0)


def mujoco_run(case, preset, duration=None):
    """The case's generator driving MuJoCo with the preset's law, for the scene's duration or
    `duration` (s). Raises `RuntimeError` if the simulation diverges or a joint runs away."""
    scene = load_scene(case, preset)
    gen = spg.SetPointGenerator.from_scene(scene)
    law = preset_keys(preset)
    if law.get("law", "implicit") != "discrete":
        raise SystemExit(f"preset {preset}: the MuJoCo column applies a discrete law")
    rate = float(law["rate_hz"])
    m, effort, velocity = mujoco_model(case, scene, gen, preset, rate)
    data = mujoco.MjData(m)
    q0 = np.asarray(scene.q0)
    data.qpos[:] = q0
    mujoco.mj_forward(m, data)
    obstacles = {m.geom(o["name"]).id for o in scene.obstacles}
    per_period = round(gen.dt * rate)
    delay = int(law.get("delay_cycles", 0))
    latency = round(float(law.get("setpoint_latency", 0.0)) * rate)
    rate_limit = float(law.get("torque_rate_limit", 0.0)) / rate
    if float(law.get("lowpass_hz", 0.0)) > 0.0:
        raise SystemExit(f"preset {preset}: the MuJoCo column has no torque low-pass")
    K, D = np.asarray(gen.stiffness), np.asarray(gen.damping)
    states = [(q0.copy(), np.zeros(m.nv))] * (delay + 1)
    setpoints = [q0.copy()] * (latency + 1)
    tau = np.zeros(m.nv)
    rows, steps, errors, tank_min = [], [], [], math.inf
    for k in range(round((duration or scene.duration) / gen.dt)):
        t = k * gen.dt
        q_v = np.array(gen.step(t, data.qpos.copy(), data.qvel.copy()))
        report = gen.report()
        errors.append(in_plane_error(report, IN_PLANE_TASK))
        tank_min = min(tank_min, float(np.min(gen.tank_energy)))
        force = np.zeros(3)
        for _ in range(per_period):
            setpoints = setpoints[1:] + [q_v]
            states = states[1:] + [(data.qpos.copy(), data.qvel.copy())]
            q, qd = states[0]
            want = K * (setpoints[0] - q) - D * qd
            if rate_limit > 0.0:
                want = np.clip(want, tau - rate_limit, tau + rate_limit)
            tau = np.clip(want, -effort, effort)
            data.qfrc_applied[:] = tau
            mujoco.mj_step(m, data)
            if not np.all(np.isfinite(data.qpos)):
                raise RuntimeError(f"MuJoCo diverged at t = {data.time:.3f} s")
            runaway = np.abs(data.qvel) > RUNAWAY_FACTOR * velocity
            if runaway.any():
                j = int(np.argmax(runaway))
                raise RuntimeError(
                    f"unstable: joint {gen.joint_names[j]} at {data.qvel[j]:.1f} rad/s, over "
                    f"{RUNAWAY_FACTOR:g} x its limit, at t = {data.time:.3f} s")
            on_obstacles = contact_force(m, data, obstacles)
            steps.append((data.time, -on_obstacles[2]))
            force += on_obstacles / per_period
        rows.append((t + gen.dt, -force[2], -gen.h_s[2]))
    rows, steps = np.array(rows), np.array(steps)
    errors = np.array(errors)
    rms = math.sqrt(float(np.mean(np.sum(errors * errors, axis=1))))
    return metrics(rows[:, 0], rows[:, 1], rows[:, 0], rows[:, 2], 0.0, rms, tank_min,
                   per_step=(steps[:, 0], steps[:, 1]))


# ---------------------------------------------------------------------------------------------
# franka-sim over FCI


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fci(case, spg_bin, python, out, duration=None):
    """`spg drive` over FCI against franka-sim; the true force is the server's contact log."""
    scene = load_scene(case, case["preset"])
    table = next(o for o in scene.obstacles if o["shape"] == "box")
    folder = out / f"fci-{case['key']}"
    folder.mkdir(parents=True, exist_ok=True)
    contacts = folder / "contacts.csv"
    port = free_port()
    server = subprocess.Popen(
        [python, str(ROOT / "tests/franka/sim_server.py"), "--port", str(port),
         "--contacts", str(contacts), "--table", *map(str, table["position"]),
         *map(str, table["size"]), "--friction", str(table["friction"]),
         *(["--surface", str(table["surface"]["stiffness"]), str(table["surface"]["damping"])]
           if table.get("surface") else [])],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 90
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                if server.poll() is not None or time.time() > deadline:
                    raise SystemExit(f"the franka-sim server ({python}) never listened")
                time.sleep(0.2)
        subprocess.run([spg_bin, "drive", str(ROOT / case["scene"]), "--robot",
                        f"franka://127.0.0.1:{port}", "--out", str(folder), "--quiet",
                        *(["--duration", str(duration)] if duration else [])],
                       check=True)
    finally:
        server.terminate()
        server.wait(timeout=30)
    name = pathlib.Path(case["scene"]).stem
    summary = json.loads((folder / f"{name}.summary.json").read_text())
    t_h, h_s = spg.read_series(str(folder / f"{name}.rrd"), "plots/h_s_base")
    log = np.loadtxt(contacts, delimiter=",", skiprows=1)
    t, normal = log[:, 0], -log[:, 3]
    h_normal = -h_s[:, 2]
    # The two clocks differ (the server starts first): aligned at the touchdown.
    shift = onset(t, normal) - onset(t_h, h_normal)
    return metrics(t, normal, t_h, h_normal, shift, task_rms(summary, IN_PLANE_TASK),
                   min(summary["min_tank_energy"]), per_step=(t, normal))


# ---------------------------------------------------------------------------------------------

ROWS = [
    ("out_of_contact_pct", "physics steps out of contact while sliding (%)", "{:.1f}"),
    ("normal_mean_n", "true normal force, mean (N)", "{:.2f}"),
    ("normal_window_std_max_n", "its std inside 0.5 s, largest (N)", "{:.3f}"),
    ("normal_window_detrended_std_max_n", "the same, each window's trend taken out (N)",
     "{:.3f}"),
    ("h_s_gap_max_n", "h_s vs the engine's force, 0.5 s means, largest gap (N)", "{:.2f}"),
    ("in_plane_rms_mm", "in-plane position error, RMS (mm)", "{:.2f}"),
    ("touchdown_peak_n", "touchdown peak (N)", "{:.1f}"),
    ("tank_min_j", "tank minimum (J)", "{:.3f}"),
]


def markdown(matrix):
    lines = []
    for case in CASES:
        columns = matrix[case["key"]]
        lines.append(f"**{case['title']}**, preset `{case['preset']}`\n")
        lines.append("| | " + " | ".join(columns) + " |")
        lines.append("|---" * (len(columns) + 1) + "|")
        for key, label, fmt in ROWS:
            cells = [c if not isinstance(c, dict) else "—" if c[key] is None else fmt.format(c[key])
                     for c in columns.values()]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spg", default=str(ROOT / "target/release/spg"))
    parser.add_argument("--franka-sim-python",
                        default=os.environ.get("SPG_FRANKA_SIM_PYTHON"))
    parser.add_argument("--out", type=pathlib.Path)
    parser.add_argument("--case", choices=[c["key"] for c in CASES], action="append")
    parser.add_argument("--duration", type=float, help="seconds instead of the scenes' own")
    args = parser.parse_args()
    matrix = {}
    with tempfile.TemporaryDirectory(prefix="spg-fidelity-") as work:
        work = pathlib.Path(work)
        for case in CASES:
            if args.case and case["key"] not in args.case:
                continue
            columns = {}
            d = args.duration
            columns["rapier, ideal"] = rapier(case, "ideal", work, d)
            columns[f"rapier, {case['preset']}"] = rapier(case, case["preset"], work, d)
            try:
                columns[f"MuJoCo, {case['preset']}"] = mujoco_run(case, case["preset"], d)
            except RuntimeError as e:
                columns[f"MuJoCo, {case['preset']}"] = str(e)
            if case["fci"]:
                if args.franka_sim_python:
                    columns["franka-sim over FCI"] = fci(case, args.spg, args.franka_sim_python,
                                                         work, d)
                else:
                    columns["franka-sim over FCI"] = "not run (no --franka-sim-python)"
            matrix[case["key"]] = columns
    CASES[:] = [c for c in CASES if c["key"] in matrix]
    table = markdown(matrix)
    print(table)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "fidelity.md").write_text(table)
        (args.out / "fidelity.json").write_text(json.dumps(matrix, indent=2))
    print(json.dumps(matrix))


if __name__ == "__main__":
    main()
