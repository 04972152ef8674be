"""The IFC presets (`assets/ifc/<name>.toml`) for the MuJoCo models: the robot's drives and
residual friction from the same files the workbench's scenes read, so that rapier and MuJoCo
simulate the same robot.

`joint_parameters(name, n)` gives each joint's MuJoCo `armature` (reflected rotor inertia, kg m²),
`frictionloss` (dry friction, N m) and `damping` (the joint's own viscous friction, N m s/rad —
not the IFC's D, which the law applies); `CONTACT_OPTION` the solver settings MuJoCo recommends
against slip (XML reference, `option/cone` and `impratio`; "Preventing slip" in the modelling
chapter): the elliptic friction cone with a large impratio; `obstacle_contact(timestep)` an
obstacle's contact as the workbench's rapier table is: the time constant over which it pulls a
penetration out, and a force that sets in continuously as the tool reaches the surface.
"""

import math
import pathlib
import tomllib

PRESETS = pathlib.Path(__file__).resolve().parent / "ifc"

CONTACT_OPTION = {"cone": "elliptic", "impratio": "10"}

# The table as the workbench simulates it: rapier softens a contact against a fixed body as a
# spring of this natural frequency and damping ratio (rapier 0.36's `static_contact_softness`,
# which `tests/ifc_robot.rs` checks these two numbers against), pulling a penetration out over the
# time constant `obstacle_time_constant` gives (spg-sim's `SimConfig::obstacle_contact_time_constant`).
RAPIER_STATIC_CONTACT_HZ = 60.0
RAPIER_STATIC_CONTACT_DAMPING_RATIO = 10.0


def obstacle_time_constant(timestep):
    """The time constant (s) over which rapier's contact with a fixed obstacle pulls a penetration
    out at a `timestep`-long substep: its penetration's rate is driven to `w / (h w + 2 zeta)`
    times its depth (w = 2 pi f), 54 ms at 1 ms."""
    w = 2.0 * math.pi * RAPIER_STATIC_CONTACT_HZ
    return (timestep * w + 2.0 * RAPIER_STATIC_CONTACT_DAMPING_RATIO) / w


# The depth (m) over which an obstacle's contact force sets in. MuJoCo's contact is a constraint
# on acceleration, present only while the two surfaces overlap: at the surface its force jumps
# from zero to all the constraint takes to stop the tool (rapier's is continuous there: its
# contacts exist before the surfaces touch, and their force grows with the penetration). A tool
# sliding under friction hops by a few micrometres on MuJoCo's elliptic cone (the contact trades
# its normal residual against the tangential one), and every hop that clears the surface was a
# physics step without any contact force: the FR3 press lost its 10 N on 2-4 % of the steps.
# With the contact detected this much before the surfaces touch (`margin`) and its impedance
# rising from 0 there to MuJoCo's default 0.95 at the surface (`solimp`, dmin 0), the force is
# continuous in the distance, hops or not; the surface the tool rests on is at most this much
# higher than the geometry (benches/README.md, "Fidelity matrix").
CONTACT_ONSET_DEPTH_M = 1e-4


def obstacle_contact(timestep):
    """An obstacle geom's MuJoCo contact attributes for the workbench's table: `solref` at the time
    constant rapier's contact has (critically damped; MuJoCo's default is 20 ms, a stiffer table
    than rapier's); the force's onset over `CONTACT_ONSET_DEPTH_M` (`margin`, and `solimp` from 0
    to MuJoCo's default 0.95, its default midpoint and power); and a priority over the robot's
    geoms so that the obstacle's `solref`, `solimp` and friction are the contact's (MJCF
    reference, `geom/priority`; a contact's margin is the larger of its two geoms')."""
    depth = f"{CONTACT_ONSET_DEPTH_M:g}"
    return {"solref": f"{obstacle_time_constant(timestep):.6g} 1", "priority": "1",
            "margin": depth, "solimp": f"0 0.95 {depth} 0.5 2"}


def preset(name):
    """The preset's keys as the scene format has them."""
    path = PRESETS / f"{name}.toml"
    with open(path, "rb") as f:
        return tomllib.load(f)


def per_joint(value, n, key, name):
    """One value for every joint, or one per joint (as the scene format has it)."""
    if isinstance(value, (int, float)):
        return [float(value)] * n
    if len(value) != n:
        raise ValueError(f"assets/ifc/{name}.toml: {key}: {len(value)} values for {n} joints")
    return [float(v) for v in value]


def joint_parameters(name, n):
    """Per joint: MuJoCo's `armature`, `frictionloss` and `damping` of preset `name`."""
    p = preset(name)
    armature = per_joint(p.get("armature", 0.0), n, "armature", name)
    coulomb = per_joint(p.get("coulomb", 0.0), n, "coulomb", name)
    viscous = per_joint(p.get("viscous", 0.0), n, "viscous", name)
    return [
        {"armature": a, "frictionloss": f, "damping": d}
        for a, f, d in zip(armature, coulomb, viscous)
    ]
