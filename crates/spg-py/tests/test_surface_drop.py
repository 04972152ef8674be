"""The contact law in MuJoCo against its closed form: a 2 kg mass dropped at speed v onto a
Kelvin–Voigt surface (k, c) at a 1 ms step, the surface written as every MuJoCo model of the
project writes it (`assets/ifc_preset.py`: `surface_contact`, `surface_solref`) — the same check
`crates/spg-sim/tests/surface_drop.rs` makes of rapier, against the same closed form
(`spg_sim::Surface::touchdown`, written out here)."""

import math
import sys

import mujoco
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "assets"))
from ifc_preset import materials, surface_contact, surface_damping, surface_solref  # noqa: E402

MASS = 2.0
STEP = 0.001
GAP = 1e-4


def closed_form(k, c, m, v):
    """Peak force, duration (to the force's zero) and rebound speed of the damped oscillator."""
    w = math.sqrt(k / m)
    zeta = c / (2.0 * math.sqrt(k * m))
    s = math.sqrt(1.0 - zeta * zeta)
    wd, sigma = w * s, zeta * w
    a, b = c, (k - c * sigma) / wd

    def force(t):
        return v * math.exp(-sigma * t) * (a * math.cos(wd * t) + b * math.sin(wd * t))

    phase = math.atan2(b * wd - sigma * a, a * wd + sigma * b)
    peak_time = phase / wd if phase > 0 else 0.0
    end = (math.pi - math.atan2(2 * zeta * s, 1 - 2 * zeta * zeta)) / wd
    rate = v * math.exp(-sigma * end) * (math.cos(wd * end) - sigma / wd * math.sin(wd * end))
    return max(force(peak_time), force(0.0)), end, max(-rate, 0.0)


def drop(surface, speed):
    """The MuJoCo drop: the ball on a vertical slide joint, no gravity, the table surfaced."""
    attrs = " ".join(f'{k}="{v}"' for k, v in surface_contact(surface).items())
    xml = f"""<mujoco><option timestep="{STEP}" gravity="0 0 0" cone="elliptic" impratio="100"/>
      <worldbody>
        <geom name="table" type="box" size="0.2 0.2 0.05" pos="0 0 -0.05" friction="0.5" {attrs}/>
        <body name="ball" pos="0 0 {0.02 + GAP}">
          <joint type="slide" axis="0 0 1"/><geom type="sphere" size="0.02" mass="{MASS}"/>
        </body>
      </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    model.geom_solref[model.geom("table").id] = surface_solref(surface, model, "ball")
    data = mujoco.MjData(model)
    data.qvel[0] = -speed
    forces, first = [], None
    for i in range(int(2.0 / STEP)):
        before = data.qvel[0]
        mujoco.mj_step(model, data)
        f = MASS * (data.qvel[0] - before) / STEP
        if first is None and f > 0:
            first = i
        if first is not None:
            forces.append(f)
            if len(forces) > 10 and max(forces[-10:]) <= 1e-9:
                break
    # As the rapier check measures it: each force a step's mean at the step's middle; the end
    # where the line through the last two whole steps in contact reaches zero.
    j = max(i for i, f in enumerate(forces) if f > 1e-9)
    a, b = forces[j - 2], forces[j - 1]
    beyond = min(b / (a - b) if a > b else 1.0, 1.5)
    end = (first + j - 1 + 0.5 + beyond) * STEP
    return max(forces), end - GAP / speed, max(data.qvel[0], 0.0)


@pytest.mark.parametrize("k", [1e3, 1e4, 3e4, 1e5])
@pytest.mark.parametrize("zeta", [0.0, 0.1, 0.2])
@pytest.mark.parametrize("speed", [0.05, 0.2])
def test_a_dropped_mass_touches_down_as_the_closed_form_says(k, zeta, speed):
    c = 2.0 * zeta * math.sqrt(k * MASS)
    surface = {"stiffness": k, "damping": c}
    measured = drop(surface, speed)
    expected = closed_form(k, c, MASS, speed)
    # Measured: within 4 % everywhere but the damped onset at 10^5 N/m (ζ = 0.2 at 0.05 m/s:
    # the peak is the damper's c v at first contact, 7.6 % high on the first step's sample).
    bound = 0.08 if (k >= 1e5 and zeta >= 0.2) else 0.05
    for what, m, e in zip(("peak force", "duration", "rebound speed"), measured, expected):
        assert abs(m - e) <= bound * e, f"{what}: {m:.4g} against {e:.4g}"


def test_every_material_is_a_layer():
    for name, m in materials().items():
        assert m["stiffness"] > 0 and m["damping"] >= 0 and m["friction"] >= 0, name
        assert m["source"], name


def test_a_damping_ratio_refers_to_the_mass_the_tool_shows():
    """A surface given by its damping ratio (as a scene's obstacle may give it) is damped for
    the mass the contact's body shows (1/Â): the drop of a 2 kg ball with ζ = 0.1 is the drop
    with c = 2 ζ √(k m), and bad numbers are refused naming the key."""
    k, zeta = 1e4, 0.1
    by_ratio = drop({"stiffness": k, "damping_ratio": zeta}, 0.2)
    c = 2.0 * zeta * math.sqrt(k * MASS)
    by_damping = drop({"stiffness": k, "damping": c}, 0.2)
    for m, e in zip(by_ratio, by_damping):
        assert abs(m - e) <= 1e-3 * max(abs(e), 1e-9), (by_ratio, by_damping)
    assert surface_damping({"stiffness": k, "damping_ratio": 0.0}, MASS) == 0.0
    for bad, key in [
        ({"stiffness": k, "damping_ratio": 1.5}, "damping_ratio"),
        ({"stiffness": k, "damping_ratio": 0.1, "damping": 5.0}, "damping_ratio"),
        ({"stiffness": k, "damping": -1.0}, "damping"),
        ({"stiffness": 0.0, "damping": 1.0}, "stiffness"),
    ]:
        with pytest.raises(ValueError, match=f"surface.{key}:"):
            surface_damping(bad, MASS)
