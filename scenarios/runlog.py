"""What a run records: per controller, one row per control step, in SI units.

Row k holds the state measured at t_k = k Ts (before the controller acts), the reference w(k)
for that instant, and the drive forces applied over [t_k, t_k + Ts). These arrays feed the
metrics, the Rerun recording and the figure, so all three show the same numbers. Positions have
the k platform coordinates of the robot (x, z [m], and phi [rad] on a 3-DOF platform), forces
its nu drive inputs (N, or N m on rotary drives).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sliding_star.model.kinematics import Geometry


@dataclass
class ControllerRun:
    """The log of one controller on one plant over one reference.

    Attributes
    ----------
    label : str
        Unique label of this controller in the scenario (entity paths use it), e.g. ``"gpc"``.
    name : str
        Registry name, e.g. ``"psd+gravity"``.
    t : ndarray, shape (K,)
        Sample times [s].
    reference : ndarray, shape (K, k)
        Desired platform position w(k) [m, rad].
    position : ndarray, shape (K, k)
        True platform position y(k) [m, rad].
    measured : ndarray, shape (K, k)
        Platform position as the sensors give it [m, rad].
    drive_position : ndarray, shape (K, nu)
        True drive positions q(k) [m or rad].
    force_command : ndarray, shape (K, nu)
        Drive forces the controller asked for [N or N m].
    force : ndarray, shape (K, nu)
        Drive forces applied (after saturation) [N or N m].
    internal_force : ndarray, shape (K,)
        Internal (antagonistic) part of ``force``, computed with the plant's true geometry [N or
        N m]: on Sliding Star signed, along the null direction of J^T; on the other robots the
        norm of the projection on the null space of R^T T (``metrics.internal_force_series``).
    loop_violation : ndarray, shape (K,)
        Largest loop-closure distance during the period [m].
    controller_time : ndarray, shape (K,)
        Wall-clock time of the controller call [s] (the only non-deterministic column).
    status : str
        ``"ok"``, or the one-line reason the run stopped early.
    wall_time : float
        Wall-clock duration of the whole closed loop [s].
    events : list of (float, str)
        Time-stamped events (a fault, a stop), [s] and text.
    diagnostics : dict of str to ndarray, shape (K,)
        Named scalars the controller reported per step (``diagnostics()``), NaN at steps where
        a name was not reported; empty for controllers without the method.
    output_names, output_units : tuple of str
        Names and units of the platform coordinates (``("x", "z")``, ``("m", "m")`` or with
        ``"phi"``, ``"rad"``).
    drive_units : tuple of str
        Unit of each drive input (``"N"`` or ``"N m"``).
    qpos : ndarray, shape (K, nq), optional
        The plant's joint coordinates at each step (what the recording draws the robot from).
    """

    label: str
    name: str
    t: np.ndarray
    reference: np.ndarray
    position: np.ndarray
    measured: np.ndarray
    drive_position: np.ndarray
    force_command: np.ndarray
    force: np.ndarray
    internal_force: np.ndarray
    loop_violation: np.ndarray
    controller_time: np.ndarray
    status: str = "ok"
    wall_time: float = 0.0
    events: list[tuple[float, str]] = field(default_factory=list)
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    output_names: tuple[str, ...] = ("x", "z")
    output_units: tuple[str, ...] = ("m", "m")
    drive_units: tuple[str, ...] = ("N", "N", "N")
    qpos: np.ndarray | None = field(default=None, repr=False)

    @property
    def error(self) -> np.ndarray:
        """Tracking error w(k) - y(k), shape (K, k) [m, rad]."""
        return self.reference - self.position

    @property
    def steps(self) -> int:
        """Number of logged control steps K."""
        return int(self.t.shape[0])

    def carriage_positions(self, geometry: Geometry) -> np.ndarray:
        """Carriage hinge points p0 + q e, shape (K, 3, 2) [m], for drawing."""
        return geometry.p0[None, :, :] + self.drive_position[:, :, None] * geometry.e[None, :, :]


@dataclass
class RunResult:
    """Everything a scenario run produced.

    Attributes
    ----------
    scenario : str
        Scenario name.
    seed : int
        Random seed of the run.
    ts : float
        Control period [s].
    geometry : Geometry or None
        The plant's true geometry (for drawing guides and arms); Sliding Star only.
    reference_t, reference_position : ndarray, shapes (M,), (M, k)
        The whole planned reference [s], [m, rad].
    runs : list of ControllerRun
        One per controller, in scenario order.
    metrics : dict
        ``{label: {metric: value}}`` as written to ``metrics.json``.
    robot : str
        The robot's name (``[plant].robot``).
    plant_model : mujoco.MjModel or None
        The plant's (perturbed) model, for drawing any robot.
    """

    scenario: str
    seed: int
    ts: float
    geometry: Geometry | None
    reference_t: np.ndarray
    reference_position: np.ndarray
    runs: list[ControllerRun]
    metrics: dict = field(default_factory=dict)
    robot: str = "sliding_star"
    plant_model: Any = field(default=None, repr=False)
