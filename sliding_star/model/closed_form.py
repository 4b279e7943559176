"""The Sliding Star model in independent coordinates, for the controllers and planners.

Physical coordinates s are the joint coordinates of the cut tree (three drives q, three arm
angles phi, the platform x, z); the loop closures f(s) = 0 tie them together; the independent
coordinates are the platform position y = (x, z). With R = ds/dy (a null-space basis of the
constraint Jacobian Phi_s whose platform rows are the identity), the equations of motion (1)

    M s'' - Phi_s^T lambda = g + T u,        f(s) = 0

become, multiplied by R^T (R^T Phi_s^T = 0) and with s'' = R y'' + R' y',

    R^T M R y'' + R^T M R' y' = R^T (g0 + g_r) + R^T T u                      (3)
    y'' = f(y, y') + g(y) F,   F = R^T g_r + R^T T u = F_g + F_tau             (4), (5)

The velocity term includes the drives' viscous friction (the MJCF's joint damping b_i on the drive
joints, ``Geometry.damping_drive``): R^T (g0 - M R' y') - J^T B J y', B = diag(b).

Everything is computed in closed form from a ``Geometry`` read off a *nominal* MJCF: the model
never sees the plant's state. ``R^T T`` is the transposed drive Jacobian J^T = (dq/dy)^T.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sliding_star.model import kinematics as kin
from sliding_star.model.compiled import kernels
from sliding_star.model.kinematics import Geometry, LegState
from sliding_star.builders.sliding_star_mjcf import load_model


@dataclass(frozen=True)
class LegTerms:
    """Per-leg quantities at one state, shared by the model's methods (arrays over the 3 legs).

    Attributes
    ----------
    legs : LegState
    jq : ndarray, shape (3, 2)
        dq_i/dy (rows of R for the drives) [-].
    jphi : ndarray, shape (3, 2)
        dphi_i/dy (rows of R for the arms) [rad/m].
    """

    legs: LegState
    jq: np.ndarray
    jphi: np.ndarray


def _symmetric(entries: tuple) -> np.ndarray:
    """The symmetric 2 x 2 matrix of its entries (11, 12, 22)."""
    a11, a12, a22 = entries
    return np.array([[a11, a12], [a12, a22]])


def _force_acceleration(drift: tuple, g: tuple, force: Sequence[float]) -> tuple[float, float]:
    """y'' = f + g F of (5) on plain floats: f (2 floats), g entries (11, 12, 22), F (2 floats)."""
    a0, a1 = drift
    f0, f1 = force
    g11, g12, g22 = g
    return a0 + (g11 * f0 + g12 * f1), a1 + (g12 * f0 + g22 * f1)


@dataclass(slots=True)
class PointTerms:
    """The reduced model (3)-(6) at one platform position y, as plain floats: the ``ModelPoint``
    of Sliding Star's compiled closed form (``RobotModel.at``).

    What the compiled kernel evaluates in one pass; the per-step arithmetic of controllers and
    planners that need a few terms fast (a few µs against about 100 µs for the numpy methods of
    ``RobotModel``, which stay the readable reference). Vectors come out as tuples of floats;
    the matrices of ``ModelPoint`` are built from the entries when asked for. (Not frozen: a
    frozen dataclass costs a call per field on every construction, four per RK4 step.)

    Attributes
    ----------
    q : tuple of 3 float
        Drive positions (inverse kinematics) [m].
    jq, jphi : tuple of 3 (float, float)
        Rows of R for the drives (J = dq/dy) [-] and the arms [rad/m], eq. (2).
    kv : tuple of 3 (float, float)
        ``R^T (g0 - M R' y') = sum_i kv_i (jphi_i . y')^2`` [kg m]: the velocity term of (3).
    mass_entries : (float, float, float)
        R^T M R entries (11, 12, 22) [kg], eq. (3).
    g_entries : (float, float, float)
        g(y) = (R^T M R)^-1 entries (11, 12, 22) [1/kg], eq. (5).
    fg : (float, float)
        F_g = R^T g_r [N], eq. (4).
    velocities : sequence of (float, float) or None
        The velocities ``f`` is evaluated at.
    damping : tuple of 3 float or None
        Viscous friction b_i of the drives [N s/m] (None: none), the term -J^T B J y' of h.
    """

    q: tuple
    jq: tuple
    jphi: tuple
    kv: tuple
    mass_entries: tuple
    g_entries: tuple
    fg: tuple
    velocities: Sequence | None = None
    damping: tuple | None = None

    @property
    def reduced_mass(self) -> np.ndarray:
        """R^T M R (2, 2) [kg], eq. (3)."""
        return _symmetric(self.mass_entries)

    @property
    def g(self) -> np.ndarray:
        """g(y) = (R^T M R)^-1 (2, 2) [1/kg], eq. (5)."""
        return _symmetric(self.g_entries)

    @property
    def gravity_force(self) -> np.ndarray:
        """F_g (2,) [N], eq. (4)."""
        return np.array(self.fg)

    @property
    def drive_jacobian(self) -> np.ndarray:
        """J = dq/dy (3, 2), eq. (4)."""
        return np.array(self.jq)

    @property
    def f(self) -> np.ndarray:
        """f(y, y'_j) (m, 2) of (5) at the velocities given [m/s^2]."""
        return np.array([self.drift(v) for v in (self.velocities if self.velocities is not None else ())]).reshape(-1, 2)

    def velocity_term(self, v0: float, v1: float) -> tuple[float, float]:
        """h = R^T (g0 - M R' y') - J^T B J y' [N] at y' = (v0, v1) [m/s], eq. (3) with the
        drives' viscous friction."""
        h0 = h1 = 0.0
        for (px, pz), (k0, k1) in zip(self.jphi, self.kv):
            p = px * v0 + pz * v1
            p *= p
            h0 += k0 * p
            h1 += k1 * p
        if self.damping is not None:
            for (j0, j1), b in zip(self.jq, self.damping):
                qd = b * (j0 * v0 + j1 * v1)  # the drive's friction force b q'
                h0 -= j0 * qd
                h1 -= j1 * qd
        return h0, h1

    def drift(self, v: Sequence[float]) -> tuple[float, float]:
        """f(y, y') = g(y) h of (5) at y' = v (2 floats) [m/s^2]."""
        h0, h1 = self.velocity_term(*v)
        g11, g12, g22 = self.g_entries
        return g11 * h0 + g12 * h1, g12 * h0 + g22 * h1

    def force_acceleration(self, v: Sequence[float], force: Sequence[float]) -> tuple[float, float]:
        """y'' = f(y, y') + g(y) F of (5) at y' = v under the resultant F (2 floats) [m/s^2]."""
        h0, h1 = self.velocity_term(*v)
        f0, f1 = force
        g11, g12, g22 = self.g_entries
        return (g11 * h0 + g12 * h1) + (g11 * f0 + g12 * f1), (g12 * h0 + g22 * h1) + (g12 * f0 + g22 * f1)

    def distribute(self, force: Sequence[float]) -> tuple[float, float, float]:
        """Minimum-norm drive forces (3 floats) [N] for the resultant F (2 floats) [N], eq. (6):
        u = J (J^T J)^-1 (F - F_g), gravity compensation included."""
        f0, f1 = force
        (a0, a1), (b0, b1), (c0, c1) = self.jq
        s11 = a0 * a0 + b0 * b0 + c0 * c0
        s12 = a0 * a1 + b0 * b1 + c0 * c1
        s22 = a1 * a1 + b1 * b1 + c1 * c1
        d0, d1 = f0 - self.fg[0], f1 - self.fg[1]
        det = s11 * s22 - s12 * s12
        l0 = (s22 * d0 - s12 * d1) / det  # (J^T J)^-1 (F - F_g)
        l1 = (s11 * d1 - s12 * d0) / det
        return a0 * l0 + a1 * l1, b0 * l0 + b1 * l1, c0 * l0 + c1 * l1

    def acceleration(self, v: Sequence[float], u: Sequence[float]) -> tuple[float, float]:
        """y'' [m/s^2] at y' = v (2 floats) under drive forces u (3 floats) [N], eqs. (4)-(5):
        y'' = g(y) (h + J^T u + F_g)."""
        h0, h1 = self.velocity_term(*v)
        f0, f1 = self.fg
        for (j0, j1), ui in zip(self.jq, u):
            f0 += j0 * ui  # J^T u + F_g, eq. (4)
            f1 += j1 * ui
        g11, g12, g22 = self.g_entries
        return g11 * (h0 + f0) + g12 * (h1 + f1), g12 * (h0 + f0) + g22 * (h1 + f1)

    def inverse_dynamics(self, v: Sequence[float], a: Sequence[float]) -> tuple[float, float]:
        """The resultant F [N] that gives y'' = a at y' = v (2 floats each), from (5):
        F = g(y)^-1 (y'' - f) = R^T M R y'' - h."""
        h0, h1 = self.velocity_term(*v)
        a0, a1 = a
        m11, m12, m22 = self.mass_entries
        return m11 * a0 + m12 * a1 - h0, m12 * a0 + m22 * a1 - h1


class ClosedFormPoint:
    """The ``ModelPoint`` of the numpy closed form (``RobotModel`` methods), where the compiled
    kernel is not built or declines y: the numbers of ``PointTerms`` to rounding.

    Raises
    ------
    WorkspaceError
        If an arm cannot reach y.
    """

    __slots__ = ("g_entries", "_model", "_y", "_velocities")

    def __init__(self, model: "RobotModel", y: Sequence[float], velocities: Sequence | None = None) -> None:
        self._model, self._y, self._velocities = model, np.array(y, dtype=float), velocities
        _f, g = model.dynamics(self._y, np.zeros(2))  # eq. (5); raises WorkspaceError out of reach
        self.g_entries = (float(g[0, 0]), float(g[0, 1]), float(g[1, 1]))

    @property
    def reduced_mass(self) -> np.ndarray:
        """R^T M R (2, 2) [kg], eq. (3)."""
        return self._model.reduced_mass(self._y)

    @property
    def g(self) -> np.ndarray:
        """g(y) = (R^T M R)^-1 (2, 2) [1/kg], eq. (5)."""
        return _symmetric(self.g_entries)

    @property
    def gravity_force(self) -> np.ndarray:
        """F_g (2,) [N], eq. (4)."""
        return self._model.gravity_force(self._y)

    @property
    def drive_jacobian(self) -> np.ndarray:
        """J = dq/dy (3, 2), eq. (4)."""
        return self._model.drive_jacobian(self._y)

    @property
    def f(self) -> np.ndarray:
        """f(y, y'_j) (m, 2) of (5) at the velocities given [m/s^2]."""
        return np.array([self.drift(v) for v in (self._velocities if self._velocities is not None else ())]).reshape(-1, 2)

    def drift(self, v: Sequence[float]) -> tuple[float, float]:
        """f(y, y') of (5) at y' = v [m/s^2]."""
        f, _g = self._model.dynamics(self._y, np.array(v, dtype=float))
        return float(f[0]), float(f[1])

    def force_acceleration(self, v: Sequence[float], force: Sequence[float]) -> tuple[float, float]:
        """y'' = f(y, y') + g(y) F of (5) at y' = v under the resultant F [m/s^2]."""
        return _force_acceleration(self.drift(v), self.g_entries, force)

    def distribute(self, force: Sequence[float]) -> np.ndarray:
        """Minimum-norm drive forces (3,) [N] for the resultant F [N], eq. (6)."""
        return self._model.distribute(self._y, np.array(force, dtype=float))

    def acceleration(self, v: Sequence[float], u: Sequence[float]) -> np.ndarray:
        """y'' (2,) [m/s^2] at y' = v under drive forces u (3,) [N], eqs. (4)-(5)."""
        return self._model.acceleration(self._y, np.array(v, dtype=float), np.array(u, dtype=float))

    def inverse_dynamics(self, v: Sequence[float], a: Sequence[float]) -> np.ndarray:
        """The resultant F (2,) [N] that gives y'' = a at y' = v, from (5): F = g^-1 (y'' - f)."""
        f, g = self._model.dynamics(self._y, np.array(v, dtype=float))
        return np.linalg.solve(g, np.array(a, dtype=float) - f)


class RobotModel:
    """Dynamics of the Sliding Star in the platform coordinates y = (x, z): a
    ``sliding_star.model.protocol.Model``.

    Parameters
    ----------
    geometry : Geometry
        Kinematic and inertial parameters, usually ``Geometry.from_model`` of the nominal MJCF.
    """

    #: The attributes of the model protocol (``sliding_star.model.mjcf_model.GenericModel``
    #: has the same): k platform coordinates y, nu drives, their names and units.
    name = "sliding_star"
    n_outputs = 2
    n_drives = 3
    output_names = ("x", "z")
    output_units = ("m", "m")
    drive_units = ("N", "N", "N")

    def __init__(self, geometry: Geometry) -> None:
        self.geometry = geometry
        g = geometry
        #: Largest drive force magnitude (3,) [N] (the actuators' ctrlrange).
        self.force_limit = np.asarray(g.force_limit, dtype=float)
        #: Positions of the drive coordinates in the joint coordinates s (3,).
        self.drive_index = np.asarray(g.qadr_drive)
        rx, rz = g.arm_com[:, 0], g.arm_com[:, 1]
        #: Per-leg inertia in the leg coordinates (q, phi), eq. (1): M_qq [kg] and M_phiphi
        #: [kg m^2] (3,), and the platform's (x, z) [kg] (2,).
        self.m_qq = g.m_carriage + g.m_arm + g.armature_drive
        self.m_pp = g.m_arm * (rx**2 + rz**2) + g.arm_inertia + g.armature_arm
        self.platform_inertia = g.m_platform + g.armature_platform
        #: Gravity on each drive coordinate, (m_carriage + m_arm) e . gravity [N] (3,), eq. (4).
        self.drive_gravity = np.array([(g.m_carriage[i] + g.m_arm[i]) * (g.e[i] @ g.gravity) for i in range(3)])
        #: Viscous friction of the drives b (3,) [N s/m] (their joint damping), and as ``PointTerms``
        #: takes it (None when every b is zero: the velocity term is then the paper's alone).
        self.damping = np.asarray(g.damping_drive, dtype=float).copy()
        self._damping = tuple(float(b) for b in self.damping) if np.any(self.damping != 0.0) else None
        #: The model in closed form compiled (``sliding_star.model._kernels.Model``: the terms of (2)-(6)
        #: at one y in one pass, for ``at`` and the compiled controllers), or None if the kernels are not built.
        self.kernel = None
        if kernels is not None:
            self.kernel = kernels.Model(
                p0=g.p0, e=g.e, length=g.length, arm_com=g.arm_com, m_arm=g.m_arm, m_qq=self.m_qq, m_pp=self.m_pp,
                g_q=self.drive_gravity, m_platform=self.platform_inertia,
                f_platform=g.m_platform * g.gravity, gravity=g.gravity, damping=self.damping)

    def __reduce__(self):
        # The compiled kernel does not pickle; the model is rebuilt from its geometry.
        return (RobotModel, (self.geometry,))

    @classmethod
    def from_mjcf(cls, path: str | Path | None = None) -> "RobotModel":
        """The nominal model of an MJCF file (default: the shipped robot)."""
        return cls(Geometry.from_model(load_model(path)))

    def at(self, y: Sequence[float], velocities: Sequence | None = None,
           near: object = None) -> "PointTerms | ClosedFormPoint":
        """The model at the platform position y (2,) [m] (``ModelPoint``): one pass of the
        compiled kernel (``PointTerms``), or the numpy closed form (``ClosedFormPoint``) where
        the kernels are not built or an arm cannot reach y (which then raises WorkspaceError).
        ``velocities``: where ``f`` is evaluated; ``near`` is not needed (one assembly mode)."""
        if self.kernel is not None:
            fields = self.kernel.evaluate(float(y[0]), float(y[1]))
            if fields is not None:
                return PointTerms(*fields, velocities, self._damping)
        return ClosedFormPoint(self, y, velocities)

    # ----------------------------------------------------------------------------- kinematics
    def inverse_kinematics(self, y: np.ndarray) -> np.ndarray:
        """Drive positions q (3,) [m] for the platform position y (2,) [m]."""
        return kin.inverse_kinematics(self.geometry, y)

    def joint_coordinates(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """All joint coordinates s (nq,) in MuJoCo's qpos order for the platform position y
        (in closed form: ``guess`` is not needed)."""
        return kin.joint_coordinates(self.geometry, y)

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Platform position y (2,) [m] from the three drive positions q (3,) [m]."""
        return kin.forward_kinematics(self.geometry, q)

    def drive_jacobian(self, y: np.ndarray) -> np.ndarray:
        """J = dq/dy (3, 2) at the platform position y; note ``R^T T = J^T``."""
        return kin.drive_jacobian(self.geometry, y)

    def conditioning(self, y: np.ndarray) -> float:
        """Singularity measure in [0, 1] (1/cond of the drive Jacobian) at y."""
        return kin.conditioning(self.geometry, y)

    def check_workspace(self, y: np.ndarray, what: str = "target") -> None:
        """Raise ``WorkspaceError`` unless y is inside the usable workspace."""
        kin.check_workspace(self.geometry, y, what)

    def leg_terms(self, y: np.ndarray) -> LegTerms:
        """Leg state and the rows of R at y, computed once and shared by the other methods."""
        g = self.geometry
        legs = kin.leg_state(g, y)
        jq, jphi = kin.leg_jacobians(g, legs)
        return LegTerms(legs=legs, jq=jq, jphi=jphi)

    def null_space(self, y: np.ndarray) -> np.ndarray:
        """R = ds/dy (nq, 2): null-space basis of Phi_s with identity platform rows, eq. (2)."""
        g, t = self.geometry, self.leg_terms(y)
        r = np.zeros((g.nq, 2))
        r[g.qadr_drive] = t.jq
        r[g.qadr_arm] = t.jphi
        r[g.qadr_platform] = np.eye(2)
        return r

    def constraint_jacobian(self, y: np.ndarray) -> np.ndarray:
        """Phi_s (6, nq): Jacobian of the loop closures f(s) = tip_i(s) - y = 0, eq. (1).

        Rows 2i, 2i+1 are the x and z components of loop i.
        """
        g = self.geometry
        legs = kin.leg_state(g, y)
        up = kin._perp(legs.u)
        phi_s = np.zeros((6, g.nq))
        for i in range(3):
            rows = slice(2 * i, 2 * i + 2)
            phi_s[rows, g.qadr_drive[i]] = g.e[i]
            phi_s[rows, g.qadr_arm[i]] = g.length[i] * up[i]
            phi_s[rows, g.qadr_platform] = -np.eye(2)
        return phi_s

    # -------------------------------------------------------------------------------- dynamics
    def _leg_inertia(self, legs: LegState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arm com offset r, its derivative w = dr/dphi (3, 2), and M_q,phi (3,)."""
        g = self.geometry
        up = kin._perp(legs.u)
        rx, rz = g.arm_com[:, 0:1], g.arm_com[:, 1:2]
        r = rx * legs.u + rz * up
        w = rx * up - rz * legs.u
        m_qp = g.m_arm * np.einsum("ij,ij->i", g.e, w)
        return r, w, m_qp

    def mass_matrix(self, y: np.ndarray) -> np.ndarray:
        """M(s) (nq, nq) of the cut tree at the configuration of platform position y, eq. (1)."""
        g = self.geometry
        legs = kin.leg_state(g, y)
        _, _, m_qp = self._leg_inertia(legs)
        m = np.zeros((g.nq, g.nq))
        d, a, p = g.qadr_drive, g.qadr_arm, g.qadr_platform
        m[d, d] = self.m_qq
        m[a, a] = self.m_pp
        m[d, a] = m_qp
        m[a, d] = m_qp
        m[p, p] = self.platform_inertia
        return m

    def _reduced(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R^T M R (2, 2), R^T (g0 - M R' y') - J^T B J y' (2,) and F_g (2,) in one pass over the legs."""
        g = self.geometry
        t = self.leg_terms(y)
        legs = t.legs
        r, w, m_qp = self._leg_inertia(legs)
        yd = np.asarray(yd, dtype=float)
        phid = t.jphi @ yd
        ue = np.einsum("ij,ij->i", legs.u, g.e)
        upe = np.einsum("ij,ij->i", kin._perp(legs.u), g.e)
        # R' y' = s'' at y'' = 0: from q'' e + L phi'' u_perp - L phi'^2 u = 0.
        qdd0 = g.length * phid**2 / ue
        phidd0 = -qdd0 * upe / g.length
        # g0 = -(Coriolis and centrifugal forces): only the drive rows, c_q = -m_a (e.r) phi'^2.
        g0_q = g.m_arm * np.einsum("ij,ij->i", g.e, r) * phid**2
        h_q = g0_q - (self.m_qq * qdd0 + m_qp * phidd0)
        h_p = -(m_qp * qdd0 + self.m_pp * phidd0)
        jq, jp = t.jq, t.jphi
        if self._damping is not None:
            h_q = h_q - self.damping * (jq @ yd)  # the drives' viscous friction -b q'
        mr = (
            np.einsum("ia,i,ib->ab", jq, self.m_qq, jq)
            + np.einsum("ia,i,ib->ab", jq, m_qp, jp)
            + np.einsum("ia,i,ib->ab", jp, m_qp, jq)
            + np.einsum("ia,i,ib->ab", jp, self.m_pp, jp)
            + np.diag(self.platform_inertia)
        )
        h = jq.T @ h_q + jp.T @ h_p
        # F_g = R^T g_r, eq. (4).
        fg = jq.T @ ((g.m_carriage + g.m_arm) * (g.e @ g.gravity)) + jp.T @ (g.m_arm * (w @ g.gravity))
        fg = fg + g.m_platform * g.gravity
        return mr, h, fg

    def reduced_mass(self, y: np.ndarray) -> np.ndarray:
        """R^T M R (2, 2) [kg] at y, eq. (3)."""
        return self._reduced(y, np.zeros(2))[0]

    def dynamics(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reduced model (5): y'' = f(y, y') + g(y) F.

        Parameters
        ----------
        y, yd : array_like, shape (2,)
            Platform position [m] and velocity [m/s].

        Returns
        -------
        f : ndarray, shape (2,)
            (R^T M R)^-1 (R^T (g0 - M R' y') - J^T B J y') [m/s^2]; exactly zero when y' = 0.
        g : ndarray, shape (2, 2)
            (R^T M R)^-1 [1/kg].
        """
        mr, h, _ = self._reduced(y, yd)
        ginv = np.linalg.inv(mr)
        return ginv @ h, ginv

    def gravity_force(self, y: np.ndarray) -> np.ndarray:
        """F_g = R^T g_r (2,) [N]: gravity as a force on the platform coordinates, eq. (4)."""
        return self._reduced(y, np.zeros(2))[2]

    def acceleration(self, y: np.ndarray, yd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Platform acceleration (2,) [m/s^2] under drive forces u (3,) [N], eqs. (4)-(5)."""
        mr, h, fg = self._reduced(y, yd)
        jq = self.leg_terms(y).jq
        return np.linalg.solve(mr, h + fg + jq.T @ np.asarray(u, dtype=float))

    def distribute(self, y: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Minimum-norm drive forces u (3,) [N] producing the resultant F (2,) [N], eq. (6).

        ``u = T^T R (R^T T T^T R)^-1 (F - F_g) = J (J^T J)^-1 (F - F_g)``: no internal preload.
        ``distribute(y, 0)`` is the gravity compensation at y.
        """
        fg = self.gravity_force(y)
        jq = self.leg_terms(y).jq
        return jq @ np.linalg.solve(jq.T @ jq, np.asarray(force, dtype=float) - fg)

    def null_direction(self, y: np.ndarray) -> np.ndarray:
        """Unit vector n (3,) spanning the null space of R^T T = J^T (antagonistic forces)."""
        jq = self.leg_terms(y).jq
        n = np.cross(jq[:, 0], jq[:, 1])
        return n / np.linalg.norm(n)

    def internal_force(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The internal (antagonistic) part of drive forces u (3,) [N] at y: it moves nothing.

        The projection of u on the null space of J^T; its norm is the internal force [N].
        """
        n = self.null_direction(y)
        return n * (n @ np.asarray(u, dtype=float))
