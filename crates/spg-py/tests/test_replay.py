"""spg.replay: a run replayed on its scene's simulated robot, as `spg replay` does, as arrays."""

import json

import numpy as np
import pytest

import spg
from conftest import SCENES


def test_a_simulated_run_replays_to_the_same_arrays(tmp_path):
    summary = spg.Scene.load(SCENES / "fr3" / "press_circle.toml").run(duration=1.0, out=tmp_path)
    rrd = tmp_path / "press_circle.rrd"
    for mode in ("open", "closed"):
        r = spg.replay(rrd, mode=mode, self_check=True, out=tmp_path / mode, plot=True)
        n = summary["steps"]
        assert r["t"].shape == (n,)
        for side in ("robot", "simulation"):
            assert r[side]["q"].shape == (n, 7)
            assert r[side]["h_s"].shape == (n, 6)
        np.testing.assert_array_equal(r["robot"]["q"], r["simulation"]["q"])
        np.testing.assert_array_equal(r["robot"]["qdot"], r["simulation"]["qdot"])
        assert np.linalg.norm(r["simulation_contact"][:, :3], axis=1).max() > 5.0
        c = r["comparison"]
        assert c["mode"] == f"{mode}_loop" and c["q_rms"] == 0.0
        stem = "replay" if mode == "open" else "replay_closed"
        written = json.loads((tmp_path / mode / f"press_circle.{stem}.json").read_text())
        assert written == c
        assert (tmp_path / mode / f"press_circle.{stem}.png").stat().st_size > 0
        # The recorded joints the replay applied are the run's own.
        t, q = spg.read_series(rrd, "joints/q")
        np.testing.assert_array_equal(q, r["robot"]["q"])


def test_what_is_no_robots_run_is_refused(tmp_path):
    spg.Scene.load(SCENES / "fr3" / "press_circle.toml").run(duration=0.2, out=tmp_path)
    with pytest.raises(spg.SpgError, match="a run of the simulation"):
        spg.replay(tmp_path / "press_circle.rrd")
    with pytest.raises(spg.SpgError, match="joints differs"):
        spg.replay(tmp_path / "press_circle.rrd", scene=SCENES / "table1_c.toml", self_check=True)
    with pytest.raises(spg.SpgError, match="mode"):
        spg.replay(tmp_path / "press_circle.rrd", mode="sideways")
    assert not list(tmp_path.glob("*replay*"))


def run_identification_motion(tmp_path, name, preset_text):
    """The identification motion's first 4 s in simulation on the preset `preset_text` (written
    as `<name>.toml`); returns the run's recording."""
    (tmp_path / f"{name}.toml").write_text(preset_text)
    scene = (SCENES / "fr3" / "identify.toml").read_text()
    scene = scene.replace('preset = "franka"', f'preset = "{tmp_path / f"{name}.toml"}"')
    scene = scene.replace('urdf = "../../assets/fr3/fr3.urdf"',
                          f'urdf = "{SCENES.parent / "assets" / "fr3" / "fr3.urdf"}"')
    (tmp_path / f"{name}_run.toml").write_text(scene)
    spg.Scene.load(tmp_path / f"{name}_run.toml").run(duration=4.0, out=tmp_path)
    return tmp_path / f"{name}_run.rrd"


def test_identify_recovers_a_hidden_rotor_inertia(tmp_path):
    """The FR3's rotor inertia ×0.7 (a preset file), run through the identification motion's
    first 4 s, identified from the stock `franka` preset: the arrays hold the hidden values."""
    text = (SCENES.parent / "assets" / "ifc" / "franka.toml").read_text()
    stock = [0.605721456, 0.605721456, 0.462474144, 0.462474144, 0.205544064, 0.205544064,
             0.205544064]
    hidden = [0.7 * a for a in stock]
    lines = [f"armature = {hidden}" if l.startswith("armature =") else l
             for l in text.splitlines()]
    rrd = run_identification_motion(tmp_path, "hidden", "\n".join(lines) + "\n")
    with pytest.raises(spg.SpgError, match="a run of the simulation"):
        spg.identify([rrd], scene=SCENES / "fr3" / "identify.toml", params=["armature"])
    r = spg.identify([rrd], scene=SCENES / "fr3" / "identify.toml", params=["armature"],
                     self_check=True, out=tmp_path / "fitted.toml")
    np.testing.assert_allclose(r["armature"], hidden, rtol=0.01)
    assert r["armature_std_error"].shape == (7,)
    assert r["rms_after"] * 3 < r["rms_before"]
    assert "armature = [" in (tmp_path / "fitted.toml").read_text()
    assert [e["parameter"] for e in r["estimates"]] == ["armature"] * 7


def test_identify_finds_a_hidden_set_point_latency(tmp_path):
    """Set-points reaching the controller 2 ms late (the `franka` preset otherwise), over the
    identification motion's first 4 s: the latency's profile keeps 2 ms, the replay there
    exact to round-off."""
    text = (SCENES.parent / "assets" / "ifc" / "franka.toml").read_text()
    assert "setpoint_latency = 0.0" in text
    rrd = run_identification_motion(
        tmp_path, "late", text.replace("setpoint_latency = 0.0", "setpoint_latency = 0.002"))
    r = spg.identify([rrd], scene=SCENES / "fr3" / "identify.toml", params=["latency"],
                     self_check=True)
    assert r["latency"] == 0.002
    profile = r["latency_profile"]
    assert profile["latencies"] == pytest.approx([0.0, 0.001, 0.002, 0.003, 0.004])
    assert profile["stock"] == 0.0
    assert r["rms_after"] < 1e-12 < r["rms_before"]
    assert r["estimates"] == []
