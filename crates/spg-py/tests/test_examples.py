"""The examples run headless, and do what they say."""

import json
import subprocess
import sys

from conftest import ROOT

EXAMPLES = ROOT / "crates" / "spg-py" / "examples"


def run_example(name, tmp_path, *args):
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        cwd=tmp_path, capture_output=True, text=True, timeout=900,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout, json.loads(done.stdout.strip().splitlines()[-1])


def test_the_spg_presses_in_mujoco_and_the_force_settles(tmp_path):
    out, r = run_example("mujoco_press.py", tmp_path, "--seconds", "4", "--plot", "press.png")
    assert (tmp_path / "press.png").stat().st_size > 10_000, out
    # Over the last second, MuJoCo's contact force is the target: the wrench level holds h_s
    # at 10 N, and h_s misses only what the static estimate leaves out (the damper torque,
    # near zero at rest) and what MuJoCo's soft contact and the tool's friction take.
    assert abs(r["h_s_fz_mean_n"] - 10.0) < 0.1, r
    assert abs(r["contact_fz_mean_n"] - 10.0) < 1.0, r
    assert r["contact_fz_std_n"] < 0.5, r
    assert r["min_tank_energy_j"] > 0.0, r


def test_spg_and_mink_follow_the_same_waypoints(tmp_path):
    out, r = run_example("mink_side_by_side.py", tmp_path, "--seconds", "6", "--no-plot")
    for name in ("spg", "mink"):
        assert r[name]["call_us"] > 0, r
        # Both follow the 5 cm/s path; the physical tip lags its set-point through the
        # impedance, a few millimetres.
        assert r[name]["tip_error_rms_mm"] < 20.0, r
    assert "tip error RMS" in out


def test_the_front_pages_python_example_runs(tmp_path):
    """README.md's Python block, run as it stands from a folder that has the repository's scenes
    and assets (it writes recordings/ there)."""
    readme = (ROOT / "README.md").read_text()
    start = readme.index("```python\nimport spg\n") + len("```python\n")
    code = readme[start:readme.index("```", start)]
    for folder in ("scenes", "assets"):
        (tmp_path / folder).symlink_to(ROOT / folder)
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    steps, status, _ = done.stdout.split(" ", 2)
    assert steps == "2500" and status == "Solved", done.stdout
    assert (tmp_path / "recordings" / "table1_c.summary.json").exists()
