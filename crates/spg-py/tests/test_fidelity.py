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
    # over these 6 s: mean 7.40 N, largest 0.5 s gap 2.89 N (the whole 22 s: mean 10.02 N).
    assert abs(m["normal_mean_n"] - 10.0) < 2.6 + 1.0, m
    assert m["h_s_gap_max_n"] < 2.6 + 1.0, m
    assert m["tank_min_j"] > 1.5, m
    # The table's force sets in continuously (`obstacle_contact`): the sliding tool has contact
    # force on every physics step (with the force jumping from zero at the surface, its hops
    # cleared the table on 2-4 % of the steps).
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
    # (measured over 3 s: 9.75 N, in contact on every step).
    monkeypatch.setattr(fidelity, "joint_parameters", bare)
    m = fidelity.mujoco_run(lbr, "lbr", duration=3.0)
    assert abs(m["normal_mean_n"] - 10.0) < 0.5, m
    assert m["out_of_contact_pct"] == 0.0, m


def test_the_scripts_fr3_is_franka_sims_fr3_with_the_workbenchs_table(fidelity, tmp_path):
    # Two writers, one robot: the script's model (the URDF's chain, the preset's drives set on
    # the compiled model) and franka-sim's (`assets/fr3/fr3_mjcf.py`, the drives in the MJCF).
    # The inverse weights MuJoCo scales its contacts' softness by must include the rotor inertia
    # in both (without recomputing them after setting the armature, joint 7's read 8153 against
    # 4.86), and both tables yield as the workbench's does.
    fr3 = case(fidelity, "fr3_press")
    scene = fidelity.load_scene(fr3, "franka")
    gen = fidelity.spg.SetPointGenerator.from_scene(scene)
    script, _, _ = fidelity.mujoco_model(fr3, scene, gen, "franka", 1000.0)
    table = scene.obstacles[0]
    xml = tmp_path / "fr3.xml"
    subprocess.run([sys.executable, str(ROOT / "assets" / "fr3" / "fr3_mjcf.py"), str(xml),
                    "--table", *map(str, table["position"]), *map(str, table["size"]),
                    "--friction", str(table["friction"])], check=True)
    spec = mujoco.MjSpec.from_file(str(xml))
    for body in spec.bodies:
        body.gravcomp = 1.0  # as franka-sim compiles it
    franka_sim = spec.compile()
    np.testing.assert_allclose(script.dof_armature, franka_sim.dof_armature)
    np.testing.assert_allclose(script.dof_invweight0, franka_sim.dof_invweight0, rtol=1e-9)
    for m in (script, franka_sim):
        g = m.geom("table").id
        # rapier's contact against a fixed body at a 1 ms step: 54 ms (tests/ifc_robot.rs).
        assert abs(m.geom_solref[g][0] - 0.0540516) < 1e-6 and m.geom_solref[g][1] == 1.0
        assert m.geom_priority[g] > max(m.geom_priority[i] for i in range(m.ngeom) if i != g)
        assert m.geom_friction[g][0] == table["friction"]
        # The force sets in over the last 0.1 mm before the surfaces touch, from zero.
        assert m.geom_margin[g] == 1e-4 and m.geom_solimp[g][0] == 0.0, m.geom_solimp[g]
        np.testing.assert_allclose(m.geom_solimp[g][1:], [0.95, 1e-4, 0.5, 2.0])
