"""Shared fixtures: the repository, the `spg` program the Python package is compared with."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENES = ROOT / "scenes"


def spg_program():
    """The `spg` program (`SPG_BIN`, else the workspace's release build)."""
    path = pathlib.Path(os.environ.get("SPG_BIN", ROOT / "target" / "release" / "spg"))
    if not path.exists():
        raise RuntimeError(
            f"{path}: no spg program to compare with; build it with `cargo build --release` "
            "or name it in SPG_BIN"
        )
    return path


@pytest.fixture(scope="session")
def spg_bin():
    return spg_program()


def run_spg(*args, check=True):
    """Runs `spg ARGS` and returns the completed process (text output)."""
    done = subprocess.run(
        [str(spg_program()), *map(str, args)], capture_output=True, text=True, timeout=600
    )
    if check and done.returncode != 0:
        raise AssertionError(f"spg {' '.join(map(str, args))} failed:\n{done.stderr}")
    return done


def cli_error(*args):
    """The message `spg ARGS` fails with (its `error: ` line, without the prefix)."""
    done = run_spg(*args, check=False)
    assert done.returncode != 0, f"spg {' '.join(map(str, args))} did not fail"
    line = done.stderr.strip().splitlines()[-1]
    assert line.startswith("error: "), done.stderr
    return line[len("error: "):]
