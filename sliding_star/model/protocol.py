"""What a robot model offers: the one interface controllers, planners, plants and scenarios use.

A model describes a redundantly actuated closed-loop robot in its independent (platform)
coordinates y (k,) [m, rad], driven by nu drives u (nu,) [N or N m]. Two implementations:

- ``sliding_star.model.closed_form.RobotModel``: Sliding Star's model in closed form (k = 2,
  nu = 3), with a compiled kernel;
- ``sliding_star.model.mjcf_model.GenericModel``: the model of any closed-loop MJCF (loops
  closed by equality constraints), computed with MuJoCo.

Both satisfy ``Model`` and give the same numbers on the same MJCF (``tests/test_model_protocol.py``).
Every method takes the platform position y first (never the joint state): a model that needs
its joint coordinates s (nq,) computes them from y with its own loop closure (warm-started
from its last solutions). The equations are those of the paper's reduced model:

- (1)-(2): the joint velocities s' = R(y) y' through the null space R of the constraint
  Jacobian Phi_s (``constraint_jacobian``, ``null_space``);
- (3): the reduced mass matrix R^T M R (``reduced_mass``);
- (5): y'' = f(y, y') + g(y) F with g = (R^T M R)^-1 (``dynamics``, ``acceleration``);
- (4): the generalised gravity force F_g(y) (``gravity_force``);
- (6): the minimum-norm distribution u = J_q^+T F of a platform force to the drives
  (``distribute``), and the internal force u - distribute(J_q^T u) (``internal_force``).

Per-step terms: ``Model.at(y)`` evaluates the model once at y and returns a ``ModelPoint``,
which gives f, g, the distribution (6), the acceleration and the inverse dynamics there
without evaluating the model again. It is how controllers and planners that need the model
every step ask for it: Sliding Star's compiled closed form answers in a few microseconds
(plain floats), a generic model in one MuJoCo pass for all the velocities it is asked for.

Capability: ``Model.kernel`` is Sliding Star's compiled closed form
(``sliding_star.model._kernels.Model``, which the compiled controllers step on) or None.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Model", "ModelPoint"]


@runtime_checkable
class ModelPoint(Protocol):
    """The model evaluated at one platform position y (``Model.at``): the terms of (3)-(6).

    Vectors go in as sequences of floats (tuples, lists or arrays) and come out as sequences
    of floats: tuples on Sliding Star's compiled closed form (the per-step arithmetic of its
    planners on plain floats), arrays otherwise; wrap them in ``np.asarray`` where an array is
    needed. The matrices are arrays.

    Attributes
    ----------
    reduced_mass : ndarray, shape (k, k)
        R^T M R at y, eq. (3).
    g : ndarray, shape (k, k)
        g(y) = (R^T M R)^-1, eq. (5).
    gravity_force : ndarray, shape (k,)
        F_g at y, eq. (4) [N, N m].
    drive_jacobian : ndarray, shape (nu, k)
        J = dq/dy (times each drive's gear), with R^T T = J^T, eq. (4).
    f : ndarray, shape (m, k)
        f(y, y'_j) of (5) at each of the m velocities ``Model.at`` was given.
    """

    reduced_mass: np.ndarray
    g: np.ndarray
    gravity_force: np.ndarray
    drive_jacobian: np.ndarray
    f: np.ndarray

    def drift(self, v: Sequence[float]) -> Sequence[float]:
        """f(y, v) (k,) of (5) at the velocity v (k,) [m/s^2, rad/s^2]: zero at v = 0."""

    def force_acceleration(self, v: Sequence[float], force: Sequence[float]) -> Sequence[float]:
        """y'' = f(y, v) + g(y) F (k,) of (5) under the resultant F (k,) [N, N m]."""

    def acceleration(self, v: Sequence[float], u: Sequence[float]) -> Sequence[float]:
        """y'' (k,) under the drive inputs u (nu,), eqs. (4)-(5): F = F_g + J^T u."""

    def distribute(self, force: Sequence[float]) -> Sequence[float]:
        """Minimum-norm drive inputs u (nu,) for the resultant F (k,), eq. (6):
        u = J (J^T J)^-1 (F - F_g), the gravity compensation included."""

    def inverse_dynamics(self, v: Sequence[float], a: Sequence[float]) -> Sequence[float]:
        """The resultant F (k,) that gives y'' = a at y' = v, from (5): F = R^T M R (a - f(y, v))."""


@runtime_checkable
class Model(Protocol):
    """The operations of a robot model (see the module docstring for the conventions).

    Attributes
    ----------
    name : str
        The robot's name.
    n_outputs : int
        k, the number of platform coordinates (degrees of freedom).
    n_drives : int
        nu, the number of drives (nu >= k; nu - k is the degree of redundancy).
    output_names, output_units : tuple of str
        Names ("x", "z", "phi", ...) and units ("m", "rad") of the platform coordinates, (k,).
    drive_units : tuple of str
        "N" (prismatic drive) or "N m" (rotary drive) of each drive, (nu,).
    force_limit : ndarray, shape (nu,)
        Largest drive input magnitude [N or N m].
    drive_index : ndarray of int, shape (nu,)
        Positions of the drive coordinates in the joint coordinates s (``joint_coordinates``).
    kernel : object or None
        The compiled closed form of the model (Sliding Star's ``_kernels.Model``), or None:
        the capability the compiled controllers need.
    """

    name: str
    n_outputs: int
    n_drives: int
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    drive_units: tuple[str, ...]
    force_limit: np.ndarray
    drive_index: np.ndarray
    kernel: Any

    # ---------------------------------------------------------------------------- kinematics
    def inverse_kinematics(self, y: np.ndarray) -> np.ndarray:
        """Drive positions q (nu,) [m or rad] at the platform position y (k,)."""

    def joint_coordinates(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """All joint coordinates s (nq,) at y, loops closed (the MJCF's qpos); ``guess`` (nq,)
        starts the loop closure where a model needs one (it picks the assembly mode)."""

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Platform position y (k,) from the drive positions q (nu,) (what the sensor computes)."""

    def check_workspace(self, y: np.ndarray, what: str = "target") -> None:
        """Raise ``WorkspaceError`` (one line naming ``what``) unless y is reachable."""

    def drive_jacobian(self, y: np.ndarray) -> np.ndarray:
        """J_q (nu, k) = dq/dy at y."""

    def conditioning(self, y: np.ndarray) -> float:
        """1/cond of J_q at y, in [0, 1] (the distribution (6) degrades as it falls)."""

    def constraint_jacobian(self, y: np.ndarray) -> np.ndarray:
        """Phi_s (m, nv) of the loop closures at y, eq. (1)."""

    def null_space(self, y: np.ndarray) -> np.ndarray:
        """R (nv, k) with Phi_s R = 0, identity platform rows and s' = R y' at y, eq. (2)."""

    # ------------------------------------------------------------------------------ dynamics
    def reduced_mass(self, y: np.ndarray) -> np.ndarray:
        """R^T M R (k, k) at y, eq. (3)."""

    def dynamics(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f, g) of the reduced model y'' = f(y, y') + g(y) F, eq. (5): f (k,) the acceleration
        of the velocity terms (zero at y' = 0), g = (R^T M R)^-1 (k, k)."""

    def gravity_force(self, y: np.ndarray) -> np.ndarray:
        """F_g (k,) at y, eq. (4): gravity as a force on the platform coordinates
        (``distribute(y, 0)`` holds the robot at rest against it)."""

    def acceleration(self, y: np.ndarray, yd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Platform acceleration y'' (k,) under drive inputs u (nu,), eqs. (2)-(6)."""

    def distribute(self, y: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Minimum-norm drive inputs u (nu,) that produce the platform force (k,), eq. (6)."""

    def internal_force(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The part of u (nu,) in the null space of J_q^T: forces the drives exert against each
        other, producing no platform force."""

    # ------------------------------------------------------------------------ per-step terms
    def at(self, y: Sequence[float], velocities: Sequence[Sequence[float]] | None = None,
           near: ModelPoint | None = None) -> ModelPoint:
        """The model evaluated once at the platform position y (k,) (``ModelPoint``).

        ``velocities`` (m, k): where ``ModelPoint.f`` and the first ``drift`` calls are wanted
        (a generic model evaluates them in the same pass); ``near``: a point this model
        evaluated nearby, whose loop closure starts this one (the assembly mode kept).
        Raises ``WorkspaceError`` (or ``NumericalError``) where y is out of reach.
        """
