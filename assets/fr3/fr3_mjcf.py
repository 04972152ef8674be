#!/usr/bin/env python3
"""Writes a mesh-free MuJoCo model (MJCF) of the workbench's FR3 (`assets/fr3/fr3.urdf`) for
franka-sim's `$FR3_MJCF`, optionally with the table of a scene — the same arm, tool and table
the rapier simulation steps, for the simulated robot that speaks FCI.

What franka-sim needs of it: joints `fr3_joint1` … `fr3_joint7`, bodies `fr3_link0` …
`fr3_link7`, one geom per link named `fr3_linkN_collision`, no actuators; link7's body frame at
the flange (0.107 m along joint 7's axis, its hinge 0.107 m behind), because franka-sim reports
that body's pose as `O_T_EE`. The fixed links below link7 (the flange, the tool) are merged
into it. The arm's links do not collide with one another (the workbench does not simulate
self-contact either); they collide with the table (geom `table`, whose friction and contact
parameters are the contact's: its priority is higher than the robot's) and the server's
ground. The table yields as the workbench's rapier table does: with `--surface K C`, as the
Kelvin–Voigt layer of stiffness K (N/m) and damping C (N s/m) a scene's surfaced table is
(`surface_contact`, its `solref` computed from the compiled model's inverse weight of link7,
which carries the tool: `surface_solref`); without, as the engine contact (`obstacle_contact`:
MuJoCo's `solref` at the time constant over which rapier's contact pulls a penetration out,
54 ms, and a force that sets in continuously over the last 0.1 mm before the surfaces touch). The joints'
armature, dry friction and viscous damping are the `franka` IFC preset's (or, with `--preset
FILE.toml`, a preset file's: a robot whose drives the workbench does not know), and contacts use
the elliptic friction cone (`assets/ifc_preset.py`): the robot the rapier scenes simulate.

Usage: fr3_mjcf.py OUT.xml [--table X Y Z SX SY SZ [--friction MU] [--surface K C]] [--preset FILE]
       (box centre and size, m; the table's stiffness N/m and damping N s/m)
"""

import argparse
import math
import os
import sys
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from ifc_preset import (  # noqa: E402
    CONTACT_OPTION, SURFACE_IMPRATIO, joint_parameters, obstacle_contact, surface_contact,
    surface_solref)
from urdf_primitives import floats, mjcf_shape, origin  # noqa: E402

URDF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fr3.urdf")
FLANGE = 0.107
# The FR3's drives and residual joint friction: the `franka` preset the rapier scenes use
# (assets/ifc/franka.toml), so that both engines simulate the same robot.
# The drives: the `franka` preset's, or a preset file's (`--preset FILE.toml`).
JOINTS = joint_parameters("franka", 7)
# franka-sim steps its model at 1 kHz, the FCI's rate.
TIMESTEP = 0.001


def rpy_matrix(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def quat(m):
    """Unit quaternion (w x y z) of a rotation matrix."""
    t = m[0][0] + m[1][1] + m[2][2]
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        return [0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s]
    i = max(range(3), key=lambda k: m[k][k])
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + m[i][i] - m[j][j] - m[k][k]) * 2
    q = [0.0] * 4
    q[0] = (m[k][j] - m[j][k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (m[j][i] + m[i][j]) / s
    q[1 + k] = (m[k][i] + m[i][k]) / s
    return q


def fmt(v):
    return " ".join(f"{x:.10g}" for x in v)


def add_geoms(body, link, shift, link_index):
    """The link's collision primitives as geoms of `body`, moved by `shift` (m, body frame)."""
    named = False
    for c in link.findall("collision"):
        xyz, rpy = origin(c)
        g = c.find("geometry")[0]
        shape = mjcf_shape(g)
        if shape is None:
            sys.exit(f"{URDF}: link {link.get('name')}: unsupported collision geometry {g.tag}")
        attrs = {"pos": fmt([xyz[k] + shift[k] for k in range(3)]), "quat": fmt(quat(rpy_matrix(rpy))),
                 "contype": "1", "conaffinity": "0", "rgba": "0.9 0.5 0.1 1",
                 "type": shape[0], "size": fmt(shape[1])}
        if not named and link_index is not None:
            attrs["name"] = f"fr3_link{link_index}_collision"
            named = True
        ET.SubElement(body, "geom", attrs)


def add_inertial(body, inertials):
    """One inertial for the (link, offset) pairs merged into `body`: mass, centre, full tensor."""
    mass = sum(m for m, _, _ in inertials)
    com = [sum(m * c[k] for m, c, _ in inertials) / mass for k in range(3)]
    full = [[0.0] * 3 for _ in range(3)]
    for m, c, i in inertials:
        d = [c[k] - com[k] for k in range(3)]
        dd = sum(x * x for x in d)
        for a in range(3):
            for b in range(3):
                full[a][b] += i[a][b] + m * ((dd if a == b else 0.0) - d[a] * d[b])
    ET.SubElement(body, "inertial", {
        "pos": fmt(com), "mass": f"{mass:.10g}",
        "fullinertia": fmt([full[0][0], full[1][1], full[2][2], full[0][1], full[0][2], full[1][2]]),
    })


def inertial_of(link, shift):
    el = link.find("inertial")
    if el is None:
        return None
    xyz, rpy = origin(el)
    if any(abs(v) > 1e-12 for v in rpy):
        sys.exit(f"{URDF}: link {link.get('name')}: rotated inertial frames are not supported")
    i = el.find("inertia")
    get = lambda k: float(i.get(k, "0"))
    tensor = [[get("ixx"), get("ixy"), get("ixz")], [get("ixy"), get("iyy"), get("iyz")], [get("ixz"), get("iyz"), get("izz")]]
    return float(el.find("mass").get("value")), [xyz[k] + shift[k] for k in range(3)], tensor


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out")
    parser.add_argument("--table", type=float, nargs=6, metavar=("X", "Y", "Z", "SX", "SY", "SZ"))
    parser.add_argument("--friction", type=float, default=0.3)
    parser.add_argument("--surface", type=float, nargs=2, metavar=("K", "C"))
    parser.add_argument("--preset", help="the drives' preset file (default: the franka preset)")
    args = parser.parse_args()
    surface = {"stiffness": args.surface[0], "damping": args.surface[1]} if args.surface else None
    global JOINTS
    if args.preset:
        JOINTS = joint_parameters(args.preset, 7)

    robot = ET.parse(URDF).getroot()
    links = {l.get("name"): l for l in robot.findall("link")}
    joints = {j.find("child").get("link"): j for j in robot.findall("joint")}
    children = {}
    for j in robot.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)

    mujoco = ET.Element("mujoco", {"model": "fr3 (spg-workbench)"})
    ET.SubElement(mujoco, "compiler", {"angle": "radian", "eulerseq": "XYZ", "autolimits": "true"})
    option = dict(CONTACT_OPTION, impratio=SURFACE_IMPRATIO) if surface else CONTACT_OPTION
    ET.SubElement(mujoco, "option", {"timestep": f"{TIMESTEP:g}", "integrator": "implicitfast", **option})
    world = ET.SubElement(mujoco, "worldbody")
    if args.table:
        x, y, z, sx, sy, sz = args.table
        table = ET.SubElement(world, "body", {"name": "table", "pos": fmt([x, y, z])})
        contact = surface_contact(surface) if surface else obstacle_contact(TIMESTEP)
        table_geom = ET.SubElement(table, "geom", {"name": "table", "type": "box", "size": fmt([sx / 2, sy / 2, sz / 2]),
                                                   "contype": "0", "conaffinity": "1", **contact,
                                                   "friction": f"{args.friction:.6g} 0.005 0.0001", "rgba": "0.6 0.6 0.6 1"})

    parent, name = world, "link0"
    for index in range(8):
        link = links[name]
        if index == 0:
            body = ET.SubElement(parent, "body", {"name": "fr3_link0"})
            shift = [0.0, 0.0, 0.0]
        else:
            j = joints[name]
            xyz, rpy = origin(j)
            axis = floats(j.find("axis").get("xyz"))
            if axis != [0.0, 0.0, 1.0]:
                sys.exit(f"{URDF}: joint {j.get('name')}: the FR3's joints turn about their z axis")
            lim = j.find("limit")
            # link7's frame at the flange: its hinge 0.107 m behind, its own shapes shifted back.
            shift = [0.0, 0.0, -FLANGE] if index == 7 else [0.0, 0.0, 0.0]
            m = rpy_matrix(rpy)
            pos = [xyz[k] + sum(m[k][c] * (-shift[c]) for c in range(3)) for k in range(3)]
            body = ET.SubElement(parent, "body", {"name": f"fr3_link{index}", "pos": fmt(pos), "quat": fmt(quat(m))})
            ET.SubElement(body, "joint", {"name": f"fr3_joint{index}", "type": "hinge", "axis": "0 0 1",
                                          "pos": fmt(shift), "range": f"{lim.get('lower')} {lim.get('upper')}",
                                          **{k: f"{v:.10g}" for k, v in JOINTS[index - 1].items()},
                                          "actuatorfrcrange": f"-{lim.get('effort')} {lim.get('effort')}"})
        inertials = []
        merged = [(link, shift, index)]
        # Fixed links below link7 (flange, tool) ride on it.
        if index == 7:
            stack = [(name, [0.0, 0.0, 0.0])]
            while stack:
                pname, poff = stack.pop()
                for cj in children.get(pname, []):
                    if cj.get("type") != "fixed":
                        continue
                    cxyz, crpy = origin(cj)
                    if any(abs(v) > 1e-12 for v in crpy):
                        sys.exit(f"{URDF}: fixed joint {cj.get('name')}: rotated tool frames are not supported")
                    child = cj.find("child").get("link")
                    off = [poff[k] + cxyz[k] for k in range(3)]
                    merged.append((links[child], [off[k] + shift[k] for k in range(3)], None))
                    stack.append((child, off))
        for l, s, i in merged:
            inertial = inertial_of(l, s)
            if inertial:
                inertials.append(inertial)
            add_geoms(body, l, s, i)
        if inertials:
            add_inertial(body, inertials)
        parent = body
        nxt = [j for j in children.get(name, []) if j.get("type") == "revolute"]
        if index < 7:
            name = nxt[0].find("child").get("link")

    if surface:
        # The layer's solref needs the compiled arm's inverse weight of the tool's body.
        import mujoco as mj
        model = mj.MjModel.from_xml_string(ET.tostring(mujoco, encoding="unicode"))
        k, c = surface_solref(surface, model, "fr3_link7")
        table_geom.set("solref", f"{k:.10g} {c:.10g}")
    ET.indent(mujoco)
    ET.ElementTree(mujoco).write(args.out, encoding="unicode")


if __name__ == "__main__":
    main()
