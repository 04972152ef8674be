"""The IFC presets (`assets/ifc/<name>.toml`) for the MuJoCo models: the robot's drives and
residual friction from the same files the workbench's scenes read, so that rapier and MuJoCo
simulate the same robot.

`joint_parameters(name, n)` gives each joint's MuJoCo `armature` (reflected rotor inertia, kg m²),
`frictionloss` (dry friction, N m) and `damping` (the joint's own viscous friction, N m s/rad —
not the IFC's D, which the law applies); `CONTACT_OPTION` the solver settings MuJoCo recommends
against slip (XML reference, `option/cone` and `impratio`; "Preventing slip" in the modelling
chapter): the elliptic friction cone with a large impratio; `obstacle_contact(timestep)` an
obstacle's contact as the workbench's rapier table is on the engine's own contact: the time
constant over which it pulls a penetration out, and a force that sets in continuously as the
tool reaches the surface; `surface_contact(surface)` and `surface_solref(surface, model, body)`
an obstacle with a surface (`assets/surfaces.toml`, read by `materials()`): its Kelvin–Voigt
layer in N/m and N s/m, as rapier's plate realises it (below).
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
    """The preset's keys as the scene format has them: a shipped preset by name, or a preset file
    (a path ending in `.toml`, e.g. what `spg identify` writes)."""
    path = pathlib.Path(name) if str(name).endswith(".toml") else PRESETS / f"{name}.toml"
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


# ---------------------------------------------------------------------------------------------
# Surfaces with a stiffness (`assets/surfaces.toml`; the workbench's `spg_sim::Surface`): a
# Kelvin–Voigt layer, F = k d + c d' along the obstacle's normal while pressed, zero once it
# would pull.
#
# MuJoCo's contact is a constraint whose reference acceleration is `a_ref = -b v - k r`
# (`solref = (-k, -b)`, the direct form), reached through an impedance d (`solimp`):
# `a = (1 - d) a0 + d a_ref` in the contact's direction, where a0 is the acceleration without the
# contact. Both are accelerations, not forces: the force is the contact's effective mass times
# them. With a small constant impedance the constraint stops being a constraint: its
# regularisation R = (1 - d)/d · Â dominates its inverse inertia A (Â: MuJoCo's approximation of
# A from the bodies' `body_invweight0`, fixed per body), and the force becomes
# f = (k_mj r + b_mj v) / ((1 - d) Â + d A) ≈ (k_mj r + b_mj v) / Â — a force law in N/m and
# N s/m once `solref = (-k Â, -c Â)`, whatever the arm's configuration (A changes with it; Â
# does not), and the contact dynamics are the layer's: `a = (1 - d) a0 − (k r + c v)/m_eff`, the
# robot's own push felt fully at d → 0. At d = 0.01 the force is within about 1 % of the law
# (the d·A term); a dropped 2 kg mass reproduces the closed form to 1–4 %
# (crates/spg-py/tests/test_surface_drop.py).
#
# Â belongs to the pair of bodies in contact, while `solref` belongs to the obstacle's geom: the
# numbers are exact for contacts with the tool's body (the body `tool_body` names), for which
# `surface_solref` computes them once the model is compiled. Friction: the contact's friction
# directions share the impedance, regularised by R / impratio: the elliptic cone with a large
# `SURFACE_IMPRATIO` keeps a sliding tool's friction at μ f_n.
SURFACE_IMPEDANCE = 0.01
SURFACE_IMPRATIO = "100"


def surface_contact(surface):
    """A surfaced obstacle geom's MuJoCo contact attributes but its `solref` (which needs the
    compiled model: `surface_solref`): priority over the robot's geoms, so that its impedance,
    solref and friction are the contact's; the constant small impedance; no margin (the layer's
    force is continuous in the depth)."""
    d = f"{SURFACE_IMPEDANCE:g}"
    return {"priority": "1", "margin": "0", "solimp": f"{d} {d} 0.001 0.5 2",
            # A placeholder until `surface_solref` (a stiffness per unit Â, undamped).
            "solref": f"{-surface['stiffness']:.6g} 0"}


def surface_solref(surface, model, tool_body):
    """The direct `solref` (-k Â, -c Â) that makes an obstacle's contact with the body
    `tool_body` (a name or an id) of the compiled `model` the Kelvin–Voigt layer `surface`
    (`stiffness` N/m and either `damping` N s/m or `damping_ratio`, as a scene's obstacle gives
    them): Â is the body's translational `body_invweight0`, as MuJoCo regularises an elliptic
    contact's normal with it. A `damping_ratio` ζ refers to the mass 1/Â the body shows
    (`surface_damping`)."""
    import mujoco  # noqa: F401 (the model's module; only its arrays are read)
    body = model.body(tool_body).id if isinstance(tool_body, str) else int(tool_body)
    a_hat = float(model.body_invweight0[body, 0])
    if not a_hat > 0.0:
        raise ValueError(f"body {tool_body}: no translational inverse weight (is it fixed?)")
    return (-surface["stiffness"] * a_hat, -surface_damping(surface, 1.0 / a_hat) * a_hat)


def surface_damping(surface, mass):
    """A surface's damping c (N s/m): its `damping`, or from its `damping_ratio` ζ for a body of
    mass `mass` (kg) along the normal, c = 2 ζ √(k m) — the rule the workbench's scenes use
    (there the mass is the tool's along the obstacle's normal at q0). Errors name the key and
    the reason, as the scenes' do."""
    k = surface.get("stiffness")
    if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0):
        raise ValueError(f"surface.stiffness: must be positive and finite (N/m), got {k!r}")
    has_c, has_zeta = "damping" in surface, "damping_ratio" in surface
    if has_c and has_zeta:
        raise ValueError("surface.damping_ratio: give `damping` (N s/m) or `damping_ratio`, not both")
    if has_zeta:
        zeta = surface["damping_ratio"]
        if not (isinstance(zeta, (int, float)) and 0.0 <= zeta <= 1.0):
            raise ValueError(f"surface.damping_ratio: must be in [0, 1], got {zeta!r}")
        return 2.0 * zeta * math.sqrt(k * mass)
    c = surface.get("damping", 0.0)
    if not (isinstance(c, (int, float)) and math.isfinite(c) and c >= 0):
        raise ValueError(f"surface.damping: must be non-negative and finite (N s/m), got {c!r}")
    return float(c)


def materials():
    """The named surfaces of `assets/surfaces.toml`, by name."""
    with open(pathlib.Path(__file__).resolve().parent / "surfaces.toml", "rb") as f:
        return tomllib.load(f)
