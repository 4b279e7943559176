"""What a robot model offers: the one interface controllers, planners, plants and scenarios use.

A model describes a redundantly actuated closed-loop robot in its independent (platform)
coordinates y (k,) [m, rad], driven by nu drives u (nu,) [N or N m]. Two implementations:

- ``sliding_star.model.closed_form.RobotModel``: Sliding Star's model in closed form (k = 2,
  nu = 3), with a compiled kernel;
- ``sliding_star.model.mjcf_model.GenericModel``: the model of any closed-loop MJCF (loops
  closed by equality constraints), computed with MuJoCo.

They are tested against each other (``tests/test_generic_model.py``). Every method takes the
platform position y first (never the joint state): a model that needs its joint coordinates
s (nq,) computes them from y with its own loop closure (warm-started from its last solution).
The equations are those of the paper's reduced model:

- (1)-(2): the joint velocities s' = R(y) y' through the null space R of the constraint
  Jacobian Phi_s (``constraint_jacobian``, ``null_space``);
- (3): the reduced mass matrix R^T M R (``reduced_mass``);
- (5): y'' = f(y, y') + g(y) F with g = (R^T M R)^-1 (``dynamics``, ``acceleration``);
- (4): the generalised gravity force F_g(y) (``gravity_force``);
- (6): the minimum-norm distribution u = J_q^+T F of a platform force to the drives
  (``distribute``), and the internal force u - distribute(J_q^T u) (``internal_force``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Model"]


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
    """

    name: str
    n_outputs: int
    n_drives: int
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    drive_units: tuple[str, ...]
    force_limit: np.ndarray

    # ---------------------------------------------------------------------------- kinematics
    def inverse_kinematics(self, y: np.ndarray) -> np.ndarray:
        """Drive positions q (nu,) [m or rad] at the platform position y (k,)."""

    def joint_coordinates(self, y: np.ndarray) -> np.ndarray:
        """All joint coordinates s (nq,) at y, loops closed (the MJCF's qpos)."""

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Platform position y (k,) from the drive positions q (nu,) (what the sensor computes)."""

    def check_workspace(self, y: np.ndarray, what: str = "target") -> None:
        """Raise ``WorkspaceError`` (one line naming ``what``) unless y is reachable."""

    def drive_jacobian(self, y: np.ndarray) -> np.ndarray:
        """J_q (nu, k) = dq/dy at y."""

    def conditioning(self, y: np.ndarray) -> float:
        """Condition number of J_q at y (the distribution (6) degrades as it grows)."""

    def constraint_jacobian(self, y: np.ndarray) -> np.ndarray:
        """Phi_s (m, nv) of the loop closures at y, eq. (1)."""

    def null_space(self, y: np.ndarray) -> np.ndarray:
        """R (nv, k) with Phi_s R = 0 and s' = R y' at y, eq. (2)."""

    # ------------------------------------------------------------------------------ dynamics
    def reduced_mass(self, y: np.ndarray) -> np.ndarray:
        """R^T M R (k, k) at y, eq. (3)."""

    def dynamics(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f, g) of the reduced model y'' = f(y, y') + g(y) F, eq. (5): f (k,) the acceleration
        of the velocity and gravity terms, g = (R^T M R)^-1 (k, k)."""

    def gravity_force(self, y: np.ndarray) -> np.ndarray:
        """The platform force (k,) that holds the robot at rest at y against gravity, eq. (4)."""

    def acceleration(self, y: np.ndarray, yd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Platform acceleration y'' (k,) under drive inputs u (nu,), eqs. (2)-(6)."""

    def distribute(self, y: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Minimum-norm drive inputs u (nu,) that produce the platform force (k,), eq. (6)."""

    def internal_force(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The part of u (nu,) in the null space of J_q^T: forces the drives exert against each
        other, producing no platform force."""
