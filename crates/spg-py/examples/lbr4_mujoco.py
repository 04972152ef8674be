"""The LBR-IV in MuJoCo, written from the project's URDF, for the examples and the Python bench.

`model(gen, table)` returns a MuJoCo model of `assets/lbr4/lbr4.urdf` (links, inertials, joint
axes and limits, collision primitives; every body gravity compensated) whose joints are the
generator's spring-dampers — MuJoCo's passive stiffness K and damping D around the spring
reference `qpos_spring`, i.e. the joint-impedance law `τ = K (q_v − q) − D q̇` applied by MuJoCo
itself — with an optional table box. With an IFC preset (`preset="lbr"`), the joints get the
preset's rotor inertia, dry friction and viscous friction (`assets/ifc/<preset>.toml`, the files
the workbench's scenes read), contacts the elliptic friction cone and the table the contact time
constant of the workbench's (`assets/ifc_preset.py`). A table with a `surface` (a dict of
`stiffness` N/m and `damping` N s/m, as `spg.Scene.obstacles` gives it) is that Kelvin–Voigt
layer instead, for robot and preset alike (`surface_contact`, `surface_solref`).
"""

import pathlib
import sys
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "assets"))
from ifc_preset import (  # noqa: E402
    CONTACT_OPTION, SURFACE_IMPRATIO, joint_parameters, obstacle_contact, surface_contact,
    surface_solref)
from urdf_primitives import chain_mjcf  # noqa: E402

URDF = ROOT / "assets" / "lbr4" / "lbr4.urdf"
# The tool pointing down, its tip sphere 1 mm above the scenes' table.
Q0 = [0.0, 0.45, 0.0, -1.85, 0.0, 0.8416, 0.0]
# The scenes' table (scenes/press_release.toml): centre, side lengths (m), friction.
TABLE = {"position": [0.5, -0.1, 0.1668], "size": [0.6, 0.8, 0.1], "friction": 0.3}
# MuJoCo's step (s).
TIMESTEP = 0.001


def model(gen, table=None, preset=None):
    """The MuJoCo model; `gen` gives K, D and the joint names it must match; `preset` names the
    IFC preset whose drives and friction the joints get (none: the ideal robot)."""
    friction = f"{table['friction'] if table else 0.3} 0.005 0.0001"
    bodies, names = chain_mjcf(URDF, friction=friction)
    assert names == gen.joint_names, (names, gen.joint_names)
    table_geom = ""
    if table is not None:
        x, y, z = table["position"]
        hx, hy, hz = (s / 2 for s in table["size"])
        # A surfaced table is its layer; else the preset's robot gets the workbench's engine
        # contact (`obstacle_contact`), the ideal one MuJoCo's default.
        if table.get("surface"):
            attributes = surface_contact(table["surface"])
        else:
            attributes = {} if preset is None else obstacle_contact(TIMESTEP)
        contact = " ".join(f'{k}="{v}"' for k, v in attributes.items())
        table_geom = (
            f'<geom name="table" type="box" size="{hx} {hy} {hz}" pos="{x} {y} {z}" '
            f'contype="0" conaffinity="1" condim="3" friction="{friction}" {contact}/>'
        )
    body_lines = "\n".join(bodies)
    xml = f"""
<mujoco model="lbr4">
  <compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
  <option timestep="{TIMESTEP}" integrator="implicitfast" gravity="0 0 -9.81"/>
  <worldbody>
    {table_geom}
{body_lines}
  </worldbody>
</mujoco>
"""
    m = mujoco.MjModel.from_xml_string(xml)
    m.jnt_stiffness[:] = gen.stiffness
    m.dof_damping[:] = gen.damping
    if preset is not None:
        for i, p in enumerate(joint_parameters(preset, m.nv)):
            m.dof_armature[i] = p["armature"]
            m.dof_frictionloss[i] = p["frictionloss"]
            m.dof_damping[i] += p["damping"]
        assert CONTACT_OPTION["cone"] == "elliptic"
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        m.opt.impratio = float(CONTACT_OPTION["impratio"])
        # MuJoCo's compile-time constants (the inverse weights its contacts' softness is scaled
        # by) again, with the rotor inertia.
        mujoco.mj_setConst(m, mujoco.MjData(m))
    if table is not None and table.get("surface"):
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        m.opt.impratio = float(SURFACE_IMPRATIO)
        # The layer in N/m for the body that carries the tool (the URDF's last link with geoms).
        tool = max(set(int(b) for b in m.geom_bodyid) - {0})
        m.geom_solref[m.geom("table").id] = surface_solref(table["surface"], m, tool)
    return m


def velocity_limits():
    """The URDF's joint velocity limits (rad/s) by joint name."""
    robot = ET.parse(URDF).getroot()
    return {
        j.get("name"): float(j.find("limit").get("velocity"))
        for j in robot.findall("joint")
        if j.get("type") == "revolute"
    }


def force_on(model, data, geom):
    """The force the robot exerts on `geom` (world axes, N), summed over their contacts."""
    total = np.zeros(3)
    f = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if geom not in (c.geom1, c.geom2):
            continue
        mujoco.mj_contactForce(model, data, i, f)
        # geom1's force on geom2 in the contact frame (normal first); the frame's rows are its
        # axes in world coordinates.
        world = c.frame.reshape(3, 3).T @ f[:3]
        total += world if c.geom2 == geom else -world
    return total
