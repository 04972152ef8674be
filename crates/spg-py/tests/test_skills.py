"""Skills from Python: a scene with phases runs to its outcome as `spg run` does, and a generator
whose phases a state machine of one's own switches (bumplessly: q_v continuous, q̇_v within the
acceleration limit per step)."""

import json
import tomllib

import numpy as np
import pytest

import spg
from conftest import ROOT, SCENES, run_spg


def test_a_scene_with_phases_runs_to_its_outcome_as_spg_run_does(tmp_path):
    scene = spg.Scene.load(SCENES / "skills" / "wipe.toml")
    summary = scene.run(out=tmp_path / "py", record=False)
    run_spg("run", SCENES / "skills" / "wipe.toml", "--out", tmp_path / "cli", "--no-record", "--quiet")
    cli = json.loads((tmp_path / "cli" / "wipe.summary.json").read_text())
    assert summary["application_outcome"] == cli["application_outcome"] == "done"
    names = [p["name"] for p in summary["phases"]]
    assert names == [p["name"] for p in cli["phases"]] == ["approach", "press", "wipe", "retract"]
    assert [p["end"] for p in summary["phases"]] == [p["end"] for p in cli["phases"]]


def test_a_state_machine_of_ones_own_switches_the_generators_phases():
    # The wipe scene's stack; two phases of our own, no monitors: hold, then 3 cm down.
    text = (SCENES / "skills" / "wipe.toml").read_text()
    doc = tomllib.loads(text)
    robot = doc["robot"]
    gen = spg.SetPointGenerator(
        ROOT / "assets" / "lbr4" / "lbr4.urdf",
        q0=robot["q0"],
        stiffness=robot["stiffness"],
        damping_ratio=robot["damping_ratio"],
        acceleration_limit=robot["acceleration_limit"],
        dt=doc["spg"]["dt"],
        stack=doc["levels"],
        phases=[
            {"name": "hold"},
            {
                "name": "down",
                "tasks": {
                    "height": {
                        "target": {"relative": {"ramp": {"from": [0.0], "to": [0.03], "t0": 0.0, "t1": 1.0}}}
                    }
                },
            },
        ],
    )
    assert gen.phases == ["hold", "down"]
    assert gen.active_phase == 0
    dt, a_max = gen.dt, robot["acceleration_limit"]
    q = np.array(robot["q0"], dtype=float)
    last_q_v, last_qdot = q.copy(), np.zeros(7)
    for k in range(1000):
        t = k * dt
        if k == 100:
            gen.switch("down", t)
            assert gen.active_phase == 1
        q_v = gen.step(t, q)
        qdot_v = gen.qdot_v
        assert np.max(np.abs(qdot_v - last_qdot)) <= a_max * dt * (1 + 1e-9), k
        np.testing.assert_allclose(q_v, last_q_v + qdot_v * dt, rtol=0, atol=1e-15)
        last_q_v, last_qdot = q_v, qdot_v
        q = q_v.copy()
    height = next(t for t in gen.report()["tasks"] if t["name"] == "height")
    # 1.8 s into "down": the ramp is over, the tip 3 cm below where the phase began (σ of the
    # height row is −z of the tip).
    start = -0.2328
    assert abs(height["sigma"][0] - (start + 0.03)) < 1e-3, height
    with pytest.raises(spg.SpgError, match="no phase 'sideways'"):
        gen.switch("sideways", 2.0)
    with pytest.raises(spg.SpgError, match="no stack 5"):
        gen.switch(5, 2.0)


def test_bad_phases_are_scene_errors_naming_the_argument():
    doc = tomllib.loads((SCENES / "skills" / "wipe.toml").read_text())
    robot = doc["robot"]
    args = dict(
        q0=robot["q0"],
        stiffness=robot["stiffness"],
        acceleration_limit=robot["acceleration_limit"],
        stack=doc["levels"],
    )
    urdf = ROOT / "assets" / "lbr4" / "lbr4.urdf"
    with pytest.raises(spg.SceneError, match=r"phases\[0\]\.deactivate\[0\]: no task 'nothing'"):
        spg.SetPointGenerator(urdf, **args, phases=[{"name": "a", "deactivate": ["nothing"]}])
    with pytest.raises(spg.SceneError, match="exits are a scene's monitors"):
        spg.SetPointGenerator(
            urdf,
            **args,
            phases=[{"name": "a", "exits": [{"when": {"time": {"above": 1.0}}, "outcome": "x"}]}],
        )
    with pytest.raises(spg.SceneError, match="phases"):
        spg.SetPointGenerator(urdf, **args, phases=[{"name": "a", "colour": "red"}])
