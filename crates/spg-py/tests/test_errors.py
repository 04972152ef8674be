"""Every way a scene can be wrong raises spg.SceneError with the message `spg check` prints;
the constructor's arguments are named; reading bad outputs raises."""

import json
import math

import numpy as np
import pytest

import spg
from conftest import SCENES, cli_error
from test_generator import press_release_arguments

BASE = (SCENES / "table1_c.toml").read_text()

# (name, text to replace, replacement, key the error names)
EDITS = [
    ("malformed", "rho = 0.01", "rho = = 0.01", ""),
    ("unknown_key", "rho = 0.01", "rho = 0.01\nrhoo = 0.02", "spg.rhoo"),
    ("unknown_task_key", "gain = 0.5", "gain = 0.5\nweight = 2", "levels[4].tasks[0].weight"),
    ("short_q0", "q0 = [0.0, 0.45, 0.0, -1.85, 0.0, 0.8416, 0.0]", "q0 = [0.0, 0.45, 0.0]",
     "robot.q0"),
    ("short_bounds", "lower = [10.0, -10.0, -10.0]", "lower = [10.0, -10.0]",
     "levels[2].tasks[0].lower"),
    ("crossed", "upper = [10.0, 10.0, 10.0]", "upper = [10.0, -20.0, 10.0]",
     "levels[2].tasks[0].upper"),
    ("frame", 'name = "wrench"\ntype = "wrench"', 'name = "wrench"\ntype = "wrench"\nframe = "hand"',
     "levels[2].tasks[0].frame"),
    ("tip", 'tip = "tool_tip"', 'tip = "gripper"', "robot.urdf"),
    ("missing_urdf", 'lbr4.urdf"', 'nothere.urdf"', "robot.urdf"),
    ("stiffness", "stiffness = 200.0", "stiffness = 0.0", "robot.stiffness[0]"),
    ("dt", "dt = 0.002", "dt = -0.002", "spg.dt"),
    ("nan", "rho = 0.01", "rho = nan", "spg.rho"),
    ("solver_iterations", "substeps = 1", "substeps = 1\nsolver_iterations = 0",
     "run.solver_iterations"),
    ("joint_drive", "substeps = 1", 'substeps = 1\njoint_drive = "springs"', "run.joint_drive"),
    ("joint_axes", 'type = "joint_position"', 'type = "joint_position"\naxes = ["x"]',
     "levels[4].tasks[0].axes"),
    ("unknown_type", 'type = "joint_position"', 'type = "joint_velocity"', "levels[4].tasks[0].type"),
    ("tank", "max = 5.0", "max = -5.0", "spg.tank.max[0]"),
    ("no_levels_key", "[[levels]]", "[[level]]", ""),
]


@pytest.mark.parametrize("name, old, new, key", EDITS, ids=[e[0] for e in EDITS])
def test_a_bad_scene_raises_the_message_spg_check_prints(tmp_path, name, old, new, key):
    assert old in BASE, f"{name}: the edit no longer applies to table1_c.toml"
    text = BASE.replace(old, new, 1)
    # The URDF is relative to the scene: the scene in a scenes/ folder beside the assets.
    (tmp_path / "assets").symlink_to(SCENES.parent / "assets")
    (tmp_path / "scenes").mkdir()
    path = tmp_path / "scenes" / f"{name}.toml"
    path.write_text(text)
    expected = cli_error("check", path)
    with pytest.raises(spg.SceneError) as loaded:
        spg.Scene.load(path)
    assert str(loaded.value) == expected
    e = loaded.value
    assert isinstance(e, ValueError)
    assert e.file == str(path) and e.key == key, (e.file, e.key, e.reason)
    assert str(e).endswith(e.reason)
    with pytest.raises(spg.SceneError) as parsed:
        spg.Scene.from_toml(text, path=path)
    assert str(parsed.value) == expected


def test_the_toml_line_is_given_where_known():
    with pytest.raises(spg.SceneError) as e:
        spg.Scene.from_toml(BASE.replace("rho = 0.01", "rho = = 0.01"), path=SCENES / "x.toml")
    line = BASE.splitlines().index(next(l for l in BASE.splitlines() if l.startswith("rho =")))
    assert e.value.line == line + 1
    assert str(e.value).startswith(f"{SCENES / 'x.toml'}:{line + 1}: ")


def test_a_missing_scene_file():
    with pytest.raises(spg.SceneError, match="nothere.toml: cannot read the scene"):
        spg.Scene.load(SCENES / "nothere.toml")


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(stiffness=[200.0] * 3 + [math.nan] + [200.0] * 3), "stiffness[3]: must be a finite number, got NaN"),
        (dict(stiffness=0.0), "stiffness[0]: must be positive"),
        (dict(q0=[0.0] * 6), "q0: expected 7 values, got 6"),
        (dict(q0=np.zeros(7) + np.inf), "q0[0]: must be a finite number, got inf"),
        (dict(dt=-1.0), "dt: must be positive"),
        (dict(tank={"max": -1.0}), "tank.max[0]"),
        (dict(tank={"capacity": 1.0}), "tank.capacity: unknown field `capacity`"),
        (dict(stack=[{"name": "x", "tasks": [{"name": "p", "type": "joint_velocity"}]}]),
         "stack[0].tasks[0].type"),
        (dict(stack=[{"name": "x", "tasks": [{"name": "p", "type": "joint_position",
                                              "target": [0.0] * 7, "gain": {1, 2}}]}]),
         "stack[0].tasks[0].gain: expected a number, string, bool, list or dict, got set"),
        (dict(base="nowhere"), "urdf: "),
        (dict(solver="simplex"), "solver"),
    ],
)
def test_the_constructor_names_the_argument(change, message):
    args = press_release_arguments()
    args.update(change)
    urdf = args.pop("urdf")
    with pytest.raises(spg.SceneError) as e:
        spg.SetPointGenerator(urdf, **args)
    assert str(e.value).startswith("SetPointGenerator(): "), str(e.value)
    assert message in str(e.value), str(e.value)


def test_a_missing_urdf_is_named():
    args = press_release_arguments()
    args.pop("urdf")
    with pytest.raises(spg.SceneError, match=r"SetPointGenerator\(\): urdf: .*nothere.urdf"):
        spg.SetPointGenerator("nothere.urdf", **args)


def test_reading_what_is_not_an_output(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.summary.json"):
        spg.read_summary(tmp_path / "nothere.summary.json")
    (tmp_path / "a.json").write_text("{ not json")
    with pytest.raises(spg.SpgError, match="not a summary"):
        spg.read_summary(tmp_path / "a.json")
    (tmp_path / "b.json").write_text(json.dumps({"x": 1}))
    with pytest.raises(spg.SpgError, match="not a summary"):
        spg.read_summary(tmp_path / "b.json")
    with pytest.raises(FileNotFoundError, match="no such recording"):
        spg.read_series(tmp_path / "nothere.rrd")
    (tmp_path / "bad.rrd").write_bytes(b"RRF2 but not really a recording")
    with pytest.raises(spg.SpgError, match="bad.rrd"):
        spg.read_series(tmp_path / "bad.rrd")
    spg.Scene.load(SCENES / "press_release.toml").run(duration=0.1, out=tmp_path)
    with pytest.raises(spg.SpgError, match="no series 'plots/nothing'.*plots/tau_s"):
        spg.read_series(tmp_path / "press_release.rrd", "plots/nothing")


ODD_VALUES = [
    None, True, -1, 2**80, 1e308, -0.0, math.nan, "", "x" * 10_000, b"bytes", [], [[]],
    [None] * 7, [[1.0] * 7] * 7, {"a": 1}, {1: 2}, object(), np.zeros((0,)),
    np.zeros((7, 7)), np.array([1 + 2j] * 7), np.array([object()] * 7), range(7),
]


def test_odd_values_raise_python_exceptions_and_never_crash():
    """Every argument of the constructor and of step given values of the wrong kind: each
    raises an ordinary exception (a Rust panic would surface as PanicException, which is not
    an Exception), and the generator still works afterwards."""
    base = press_release_arguments()
    urdf = base.pop("urdf")
    for key in base:
        for value in ODD_VALUES:
            args = dict(base, **{key: value})
            try:
                spg.SetPointGenerator(urdf, **args)
            except Exception:
                pass
    gen = spg.SetPointGenerator(urdf, **base)
    q0 = np.array(base["q0"])
    for value in ODD_VALUES:
        for call in (lambda: gen.step(0.0, value), lambda: gen.step(0.0, q0, value),
                     lambda: gen.step(value, q0)):
            try:
                call()
            except Exception:
                pass
    assert gen.step(0.0, q0).shape == (7,)
    for value in ODD_VALUES[:12]:
        for call in (lambda: spg.Scene.from_toml(value), lambda: spg.read_summary(value),
                     lambda: spg.read_series(value), lambda: spg.Scene.load(value)):
            try:
                call()
            except Exception:
                pass
