"""The fidelity matrix's MuJoCo column (`benches/fidelity.py`), shortened: the script applies the
preset's discrete, delayed law to MuJoCo's robot, and that law behaves as the workbench's does —
the light arm without rotor inertia runs away under a 1 kHz law one cycle late, the preset's arm
holds the stack's 10 N."""

import importlib.util
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from conftest import ROOT


@pytest.fixture(scope="module")
def fidelity():
    spec = importlib.util.spec_from_file_location("fidelity", ROOT / "benches" / "fidelity.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def case(fidelity, key):
    return next(c for c in fidelity.CASES if c["key"] == key)


def test_the_fr3_presses_in_mujoco_under_the_franka_law(fidelity):
    m = fidelity.mujoco_run(case(fidelity, "fr3_press"), "franka", duration=6.0)
    # The wrench task holds h_s at 10 N; the true force is off it by what the joints' dry
    # friction can hide at the pose (2.6 N) and the ideal robot's 1 N of dynamics. Measured
    # over these 6 s on the table's surface: mean 7.40 N, largest 0.5 s gap 2.88 N (the whole
    # 22 s: mean 9.98 N).
    assert abs(m["normal_mean_n"] - 10.0) < 2.6 + 1.0, m
    assert m["h_s_gap_max_n"] < 2.6 + 1.0, m
    assert m["tank_min_j"] > 1.5, m
    # The surface's force is continuous in the depth: the sliding tool has contact force on
    # every physics step (on MuJoCo's engine contact, with the force jumping from zero at the
    # surface, its hops cleared the table on 2-4 % of the steps).
    assert m["out_of_contact_pct"] == 0.0, m


def test_the_bare_lbr4_runs_away_under_a_late_1_khz_law_and_its_drives_hold_it(fidelity,
                                                                             monkeypatch):
    lbr = case(fidelity, "table1_c")
    late_1khz = {"law": "discrete", "rate_hz": 1000.0, "delay_cycles": 1}
    monkeypatch.setattr(fidelity, "preset_keys", lambda name: late_1khz)
    bare = fidelity.joint_parameters
    monkeypatch.setattr(fidelity, "joint_parameters",
                        lambda name, n: [dict(p, armature=0.0) for p in bare(name, n)])
    with pytest.raises(RuntimeError, match="unstable: joint"):
        fidelity.mujoco_run(lbr, "lbr", duration=1.0)
    # With the preset's rotor inertia the same law holds the arm, and the stack its 10 N
    # (measured over 4 s: 9.88 N, in contact on every step; over 3 s, 9.34 N: on the table's
    # surface the force is still settling in the slide's first second, which 3 s leave alone).
    monkeypatch.setattr(fidelity, "joint_parameters", bare)
    m = fidelity.mujoco_run(lbr, "lbr", duration=4.0)
    assert abs(m["normal_mean_n"] - 10.0) < 0.5, m
    assert m["out_of_contact_pct"] == 0.0, m


def test_the_scripts_fr3_is_franka_sims_fr3_with_the_workbenchs_table(fidelity, tmp_path):
    # Two writers, one robot: the script's model (the URDF's chain, the preset's drives set on
    # the compiled model) and franka-sim's (`assets/fr3/fr3_mjcf.py`, the drives in the MJCF).
    # The inverse weights MuJoCo scales its contacts' softness by must include the rotor inertia
    # in both (without recomputing them after setting the armature, joint 7's read 8153 against
    # 4.86), and both tables are the scene's surface, the Kelvin–Voigt layer in N/m for the body
    # that carries the tool (`surface_solref`: the layer's k and c times its inverse weight).
    fr3 = case(fidelity, "fr3_press")
    scene = fidelity.load_scene(fr3, "franka")
    gen = fidelity.spg.SetPointGenerator.from_scene(scene)
    script, _, _ = fidelity.mujoco_model(fr3, scene, gen, "franka", 1000.0)
    table = scene.obstacles[0]
    surface = table["surface"]
    assert surface == {"stiffness": 5e4, "damping": 60.0}, surface  # the `table` material
    xml = tmp_path / "fr3.xml"
    subprocess.run([sys.executable, str(ROOT / "assets" / "fr3" / "fr3_mjcf.py"), str(xml),
                    "--table", *map(str, table["position"]), *map(str, table["size"]),
                    "--friction", str(table["friction"]),
                    "--surface", str(surface["stiffness"]), str(surface["damping"])], check=True)
    spec = mujoco.MjSpec.from_file(str(xml))
    for body in spec.bodies:
        body.gravcomp = 1.0  # as franka-sim compiles it
    franka_sim = spec.compile()
    np.testing.assert_allclose(script.dof_armature, franka_sim.dof_armature)
    np.testing.assert_allclose(script.dof_invweight0, franka_sim.dof_invweight0, rtol=1e-9)
    tools = {"script": fidelity.tool_body(script, "tool_tip"),
             "franka-sim": franka_sim.body("fr3_link7").id}
    for name, m in (("script", script), ("franka-sim", franka_sim)):
        g = m.geom("table").id
        a_hat = m.body_invweight0[tools[name], 0]
        np.testing.assert_allclose(m.geom_solref[g], [-5e4 * a_hat, -60.0 * a_hat], rtol=1e-9)
        assert m.geom_priority[g] > max(m.geom_priority[i] for i in range(m.ngeom) if i != g)
        assert m.geom_friction[g][0] == table["friction"]
        # A small constant impedance (the contact a force law), no onset band.
        assert m.geom_margin[g] == 0.0, m.geom_margin[g]
        np.testing.assert_allclose(m.geom_solimp[g], [0.01, 0.01, 1e-3, 0.5, 2.0])
        assert m.opt.impratio == 100.0 and m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


@pytest.mark.parametrize("key", ["fr3_press", "table1_c", "fr3_press_foam"])
def test_the_touchdown_is_the_same_in_rapier_and_mujoco_on_the_tables_surface(fidelity, key,
                                                                            tmp_path):
    # The touchdown peak (the largest 2 ms mean of the normal force in the first second of
    # contact) on the scene's surface, its robot's preset, rapier and MuJoCo in-process: within
    # 20 % (the fidelity matrix, whole runs: 17.7 and 17.8 N on the FR3, 22.0 and 22.2 N on the
    # LBR-IV, 7.7 and 7.7 N on the foam pad; on the engines' own contacts they were 5-7x apart).
    c = case(fidelity, key)
    r = fidelity.rapier(c, c["preset"], tmp_path, duration=3.0)
    m = fidelity.mujoco_run(c, c["preset"], duration=3.0)
    a, b = r["touchdown_peak_n"], m["touchdown_peak_n"]
    assert abs(a - b) <= 0.2 * min(a, b), (a, b)
