"""Hierarchical set-point generation for joint-impedance robots (spg-workbench).

`Scene` loads, checks and runs scene files as the `spg` program does; `SetPointGenerator`
steps the SPG from your own loop or simulator; `read_summary` and `read_series` read a run's
outputs back. Errors are `SceneError` and `SpgError` (both `ValueError`s) with the messages the
`spg` program prints.
"""

from os import PathLike
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, PathLike]
_Vector = Union[npt.ArrayLike, Sequence[float]]
_PerJoint = Union[float, Sequence[float], npt.ArrayLike]

class SceneError(ValueError):
    """A scene that cannot be used (a file, TOML text, or SetPointGenerator arguments).

    The message is the one `spg check` prints: ``file[:line]: key: reason``.
    """

    file: str
    """The scene file (``SetPointGenerator()`` for the constructor's arguments)."""
    key: str
    """The key path at fault, e.g. ``levels[2].tasks[0].lower`` (empty for the whole file)."""
    line: Optional[int]
    """The 1-based line, where the TOML parser gives one."""
    reason: str
    """What is wrong."""

class SpgError(ValueError):
    """Something refused that is not a scene problem: a joint vector of the wrong length, a run
    that could not write its outputs, a recording or summary that cannot be read."""

class Scene:
    """A scene: robot, obstacles, SPG settings, task stack and run, loaded and checked."""

    @staticmethod
    def load(path: _Path) -> "Scene":
        """Reads and checks the scene file at `path` (paths in it are relative to the file).

        Raises SceneError naming the file, key and reason."""
    @staticmethod
    def from_toml(text: str, path: Optional[_Path] = None) -> "Scene":
        """Checks scene TOML `text` as if it were the file at `path` (default ``scene.toml`` in
        the current folder), which names the scene, anchors relative paths and is named in
        errors."""
    def check(self) -> Dict[str, Any]:
        """What `spg check` reports: joints, levels, tasks, obstacles, duration (s)."""
    @property
    def name(self) -> str:
        """The file stem; outputs are ``<name>.summary.json``, ``<name>.rrd``, …"""
    @property
    def path(self) -> Path:
        """The scene file's path."""
    @property
    def description(self) -> str: ...
    @property
    def dof(self) -> int:
        """Number of joints of the chain."""
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def q0(self) -> List[float]:
        """The start configuration (rad)."""
    @property
    def dt(self) -> float:
        """The SPG period ΔT (s)."""
    @property
    def duration(self) -> float:
        """The run's duration (s)."""
    @property
    def obstacles(self) -> List[Dict[str, Any]]:
        """The obstacles in base coordinates: name, shape, size (box, m) or radius/length,
        position (m), quaternion ``[x, y, z, w]``, friction, restitution — to build the same
        world in another simulator."""
    def run(
        self,
        duration: Optional[float] = None,
        out: Optional[_Path] = None,
        record: bool = True,
        progress: Optional[Callable[[int, int], Any]] = None,
    ) -> Dict[str, Any]:
        """Simulates the scene as `spg run` does; returns the summary written to
        ``<out>/<name>.summary.json`` (and writes ``<name>.rrd``/``.rbl`` when `record`).

        `progress(steps_done, steps_total)` is called every 100 SPG steps and at the end; an
        exception it raises stops the run. The GIL is released while it runs. Ctrl-C stops it
        like SIGINT stops `spg run`: what was reached is written as ``<name>.interrupted.*`` and
        KeyboardInterrupt is raised."""

class SetPointGenerator:
    """The hierarchical set-point generator: every ΔT it reads the measured joint state and
    returns the set-point q_v a joint-impedance robot ``τ = K(q_v − q) − D q̇ + τ_g`` should
    hold, solving one QP per priority level under joint limits and the energy tank.

    Every argument after `urdf` has the shape of the scene format's key of the same name
    (``[robot]``, ``[robot.ifc]`` as `ifc`, ``[spg]``, ``[[levels]]`` as `stack`,
    ``[[obstacles]]``; scenes/README.md);
    what is not given takes the scene format's default.
    """

    def __init__(
        self,
        urdf: _Path,
        *,
        q0: _Vector,
        stiffness: _PerJoint,
        acceleration_limit: _PerJoint,
        stack: Sequence[Mapping[str, Any]],
        base: Optional[str] = None,
        tip: Optional[str] = None,
        damping: Optional[_PerJoint] = None,
        damping_ratio: Optional[float] = None,
        limits: Optional[Mapping[str, _PerJoint]] = None,
        dt: Optional[float] = None,
        rho: Optional[float] = None,
        solver: Optional[str] = None,
        tank: Optional[Mapping[str, Any]] = None,
        obstacles: Optional[Sequence[Mapping[str, Any]]] = None,
        ifc: Optional[Mapping[str, Any]] = None,
        phases: Optional[Sequence[Mapping[str, Any]]] = None,
    ) -> None:
        """Raises SceneError naming the argument at fault (``SetPointGenerator(): stiffness[3]:
        is NaN``). `phases`: the scene format's ``[[phases]]`` without exits, one stack per phase
        (the first active) for a state machine of your own, switched with `switch`."""
    @staticmethod
    def from_scene(scene: Scene) -> "SetPointGenerator":
        """The scene's generator, at its q0 (every phase's stack, for a scene with phases)."""
    def switch(self, phase: Union[int, str], t: float) -> None:
        """Makes `phase` (name or index) active from time `t` on, between steps: q_v, the last
        q̇_v and the tank carry over; the phase's bounds run on the time since `t`, its
        "initial" and "relative" bounds start where the robot is. SpgError for no such phase."""
    @property
    def phases(self) -> List[str]:
        """The phases' names (empty without phases)."""
    @property
    def active_phase(self) -> int:
        """The active phase's index."""
    def step(
        self, t: float, q: _Vector, qdot: Optional[_Vector] = None
    ) -> npt.NDArray[np.float64]:
        """One SPG step at time `t` (s) with the measured `q` (rad) and, if known, `qdot`
        (rad/s; else estimated from the previous `q`). Returns the new set-point q_v.

        Any array-like of `dof` numbers is taken (float or integer, strided or not); another
        length raises SpgError. A NaN or infinite state holds the set-point, as in Rust, and
        ``report()["outcome"]`` says why. The GIL is released while it steps."""
    def report(self) -> Dict[str, Any]:
        """What the last step did: ``t``, ``outcome``, ``held_reason``, ``levels``, ``tasks``,
        ``joint_bounds`` (per joint: q̇_v bounds and what set each), ``qdot_v``, ``q_v_start``,
        ``q_v``, ``tau_s``, ``h_s`` (the static tip wrench estimate, base axes), ``h_s_band``
        (the band the robot's known joint friction can hide in it), ``tank_energy``,
        ``seconds`` (the step's wall time in Rust)."""
    @property
    def q_v(self) -> npt.NDArray[np.float64]:
        """The current set-point (rad)."""
    @property
    def qdot_v(self) -> npt.NDArray[np.float64]:
        """The last applied q̇_v (rad/s)."""
    @property
    def tank_energy(self) -> npt.NDArray[np.float64]:
        """Tank energy per joint (J)."""
    @property
    def h_s(self) -> npt.NDArray[np.float64]:
        """The last step's static tip wrench estimate ``J⁺ᵀ K (q_v − q)`` (base axes: N, Nm)."""
    @property
    def h_s_band(self) -> npt.NDArray[np.float64]:
        """The band the robot's known joint friction (its scene's preset) can hide in ``h_s``,
        per component (N, Nm): ``Σ_j |(J⁺ᵀ)_rj| (coulomb_j + viscous_j |q̇_j|)``."""
    @property
    def step_seconds(self) -> float:
        """The last step's wall time inside Rust (s)."""
    @property
    def dof(self) -> int: ...
    @property
    def dt(self) -> float:
        """The SPG period ΔT (s): call `step` once per period."""
    @property
    def stiffness(self) -> npt.NDArray[np.float64]:
        """K (Nm/rad) the generator assumes the robot holds."""
    @property
    def damping(self) -> npt.NDArray[np.float64]:
        """D (Nm s/rad) the generator assumes the robot applies."""
    @property
    def joint_names(self) -> List[str]: ...

def read_summary(path: _Path) -> Dict[str, Any]:
    """Reads ``<scene>.summary.json`` as a dict."""

def read_series(
    rrd: _Path, entity: Optional[str] = None
) -> Union[
    Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]],
    Dict[str, Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]],
]:
    """The scalar series of a recording: for `entity` (e.g. ``"plots/tau_s"``), ``(t, values)``
    with values one row per time; without, a dict of all of them by entity path."""
