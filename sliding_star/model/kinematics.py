"""Geometry and closed-form kinematics of the Sliding Star.

Plane x-z, z up. Leg i has a guide through the point ``p0[i]`` (the carriage hinge at drive
position q = 0) along the unit vector ``e[i]``; its carriage hinge is at ``p0[i] + q[i] e[i]``;
its arm of length ``L[i]`` points from the hinge along ``u(phi) = (cos phi, sin phi)`` and its
tip meets the platform point y = (x, z)::

    p0[i] + q[i] e[i] + L[i] u(phi[i]) = y                              (loop closure f(s) = 0)

Everything here is read from a compiled MJCF (``Geometry.from_model``), so a perturbed plant and
the nominal model each have their own geometry. Arrays: y (2,), q (3,), phi (3,), s (nq,).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.model.compiled import kernels
from sliding_star.errors import ModelError, NumericalError, WorkspaceError

#: Smallest inverse condition number of the drive Jacobian accepted by the workspace check.
MIN_CONDITIONING = 0.2
#: Margin kept from the drive joint limits by the workspace check [m].
LIMIT_MARGIN = 0.005


def _perp(v: np.ndarray) -> np.ndarray:
    """Rotate 2-D vectors (..., 2) by +90 degrees (from +x towards +z)."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


@dataclass(frozen=True)
class Geometry:
    """Kinematic and inertial description of one Sliding Star (nominal or perturbed).

    Attributes
    ----------
    p0 : ndarray, shape (3, 2)
        Carriage hinge position at drive position 0, per leg [m].
    e : ndarray, shape (3, 2)
        Unit guide directions [-].
    length : ndarray, shape (3,)
        Arm lengths, hinge to tip [m].
    phi_offset : ndarray, shape (3,)
        Absolute arm angle minus the arm joint coordinate [rad] (0 for the shipped MJCF).
    platform_offset : ndarray, shape (2,)
        Platform point minus the platform joint coordinates (x, z) [m].
    drive_range : ndarray, shape (3, 2)
        Joint limits of the drives [m].
    force_limit : ndarray, shape (3,)
        Largest drive force magnitude [N] (actuator ctrlrange).
    m_carriage, m_arm : ndarray, shape (3,)
        Carriage and arm masses [kg].
    arm_com : ndarray, shape (3, 2)
        Arm centre of mass in the arm frame (along the arm, across it) [m].
    arm_inertia : ndarray, shape (3,)
        Arm moment of inertia about its centre of mass, about the hinge axis [kg m^2].
    m_platform : float
        Platform mass including any payload [kg].
    armature_drive, armature_arm : ndarray, shape (3,)
        Joint armature [kg] and [kg m^2].
    armature_platform : ndarray, shape (2,)
        Platform joint armature [kg].
    gravity : ndarray, shape (2,)
        Gravity acceleration in the x-z plane [m/s^2].
    qadr_drive, qadr_arm : ndarray of int, shape (3,)
        Indices of the drive and arm coordinates in qpos (and qvel: nq = nv).
    qadr_platform : ndarray of int, shape (2,)
        Indices of platform_x, platform_z in qpos.
    nq : int
        Number of joint coordinates of the cut tree.
    damping_drive : ndarray, shape (3,)
        Viscous friction b of each drive [N s/m]: the joint damping of the drive joints (the
        velocity term of (3) gets -b q').
    """

    p0: np.ndarray
    e: np.ndarray
    length: np.ndarray
    phi_offset: np.ndarray
    platform_offset: np.ndarray
    drive_range: np.ndarray
    force_limit: np.ndarray
    m_carriage: np.ndarray
    m_arm: np.ndarray
    arm_com: np.ndarray
    arm_inertia: np.ndarray
    m_platform: float
    armature_drive: np.ndarray
    armature_arm: np.ndarray
    armature_platform: np.ndarray
    gravity: np.ndarray
    qadr_drive: np.ndarray
    qadr_arm: np.ndarray
    qadr_platform: np.ndarray
    nq: int
    damping_drive: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "Geometry":
        """Read the geometry from a compiled model at its reference configuration qpos0."""
        mjcf.check_contract(model)
        data = mujoco.MjData(model)
        data.qpos[:] = model.qpos0
        mujoco.mj_kinematics(model, data)
        xz = [0, 2]
        p0, e, length, phi_off, drange = [], [], [], [], []
        m_c, m_a, com, inertia, arm_d, arm_a = [], [], [], [], [], []
        qd, qa, damping = [], [], []
        for i in mjcf.LEGS:
            jd, ja = model.joint(f"drive{i}"), model.joint(f"arm{i}")
            ei = data.xaxis[jd.id][xz]
            if abs(data.xaxis[jd.id][1]) > 1e-9 or abs(np.linalg.norm(ei) - 1) > 1e-9:
                raise ModelError(f"joint 'drive{i}' must lie in the x-z plane")
            hinge = data.xanchor[ja.id][xz]
            q_ref = model.qpos0[jd.qposadr[0]]
            tip = data.site(f"arm{i}_tip").xpos[xz]
            r0 = tip - hinge
            arm_axis = data.xaxis[ja.id]
            if abs(abs(arm_axis[1]) - 1) > 1e-9:
                raise ModelError(f"joint 'arm{i}' must have its axis along y")
            if arm_axis[1] > 0:  # the convention is axis -y (angles counter-clockwise in x-z)
                raise ModelError(f"joint 'arm{i}' must have axis 0 -1 0")
            li = float(np.linalg.norm(r0))
            ui = r0 / li
            p0.append(hinge - q_ref * ei)
            e.append(ei)
            length.append(li)
            phi_off.append(np.arctan2(ui[1], ui[0]) - model.qpos0[ja.qposadr[0]])
            drange.append(model.jnt_range[jd.id] if model.jnt_limited[jd.id] else [-np.inf, np.inf])
            body = model.body(f"arm{i}")
            c = data.xipos[body.id][xz] - hinge
            com.append([c @ ui, c @ _perp(ui)])
            rot = data.ximat[body.id].reshape(3, 3)
            inertia.append((rot @ np.diag(model.body_inertia[body.id]) @ rot.T)[1, 1])
            m_a.append(model.body_mass[body.id])
            m_c.append(model.body_mass[model.body(f"carriage{i}").id])
            arm_d.append(model.dof_armature[jd.dofadr[0]])
            damping.append(model.dof_damping[jd.dofadr[0]])
            arm_a.append(model.dof_armature[ja.dofadr[0]])
            qd.append(jd.qposadr[0])
            qa.append(ja.qposadr[0])
        jx, jz = model.joint("platform_x"), model.joint("platform_z")
        qp = np.array([jx.qposadr[0], jz.qposadr[0]])
        plat = model.body(mjcf.PLATFORM)
        site = data.site(mjcf.PLATFORM).xpos[xz]
        force = []
        for name in mjcf.ACTUATORS:
            a = model.actuator(name)
            lo, hi = (a.ctrlrange if a.ctrllimited[0] else (-np.inf, np.inf))
            force.append(min(abs(lo), abs(hi)))
        return cls(
            p0=np.array(p0),
            e=np.array(e),
            length=np.array(length),
            phi_offset=np.array(phi_off),
            platform_offset=site - model.qpos0[qp],
            drive_range=np.array(drange, dtype=float),
            force_limit=np.array(force, dtype=float),
            m_carriage=np.array(m_c),
            m_arm=np.array(m_a),
            arm_com=np.array(com),
            arm_inertia=np.array(inertia),
            m_platform=float(model.body_subtreemass[plat.id]),
            armature_drive=np.array(arm_d),
            armature_arm=np.array(arm_a),
            armature_platform=np.array([model.dof_armature[jx.dofadr[0]], model.dof_armature[jz.dofadr[0]]]),
            gravity=np.asarray(model.opt.gravity)[xz].copy(),
            qadr_drive=np.array(qd),
            qadr_arm=np.array(qa),
            qadr_platform=qp,
            nq=int(model.nq),
            damping_drive=np.array(damping, dtype=float),
        )

    @property
    def n(self) -> np.ndarray:
        """Unit normals of the guides, ``e`` rotated by +90 degrees, shape (3, 2)."""
        return _perp(self.e)


@dataclass(frozen=True)
class LegState:
    """Joint coordinates of the three legs for one platform position.

    Attributes
    ----------
    q : ndarray, shape (3,)
        Drive (carriage) positions [m].
    phi : ndarray, shape (3,)
        Absolute arm angles from +x towards +z [rad].
    u : ndarray, shape (3, 2)
        Unit vectors along the arms, hinge to tip.
    """

    q: np.ndarray
    phi: np.ndarray
    u: np.ndarray


def leg_state(geom: Geometry, y: np.ndarray) -> LegState:
    """Closed-form inverse kinematics of the three legs (outer branch: carriage beyond the tip).

    With ``y - p0 = a e + b n``: ``q = a + sqrt(L^2 - b^2)`` and ``u = ((a - q) e + b n) / L``.

    Parameters
    ----------
    geom : Geometry
    y : array_like, shape (2,)
        Platform position (x, z) [m].

    Raises
    ------
    WorkspaceError
        If an arm cannot reach the platform point.
    """
    y = np.asarray(y, dtype=float)
    rel = y[None, :] - geom.p0
    a = np.einsum("ij,ij->i", rel, geom.e)
    b = np.einsum("ij,ij->i", rel, geom.n)
    disc = geom.length**2 - b**2
    if not np.all(np.isfinite(disc)) or np.any(disc <= 0.0):
        bad = [str(i + 1) for i in np.flatnonzero(~(disc > 0.0))]
        raise WorkspaceError(
            f"platform position ({y[0]:.4f}, {y[1]:.4f}) m is out of reach of arm {', '.join(bad)}"
        )
    root = np.sqrt(disc)
    q = a + root
    u = (-root)[:, None] * geom.e + b[:, None] * geom.n
    u = u / geom.length[:, None]
    phi = np.arctan2(u[:, 1], u[:, 0])
    return LegState(q=q, phi=phi, u=u)


def null_directions(geom: Geometry, y: np.ndarray) -> np.ndarray:
    """Unit null vectors of J^T for many platform positions at once (for logs and metrics).

    Row k spans the drive forces that move nothing at ``y[k]`` (the antagonistic direction):
    ``J_k^T n_k = 0`` with ``J_k = dq/dy`` (rows ``u_i / (u_i . e_i)``, see ``leg_jacobians``).

    Parameters
    ----------
    geom : Geometry
    y : array_like, shape (K, 2)
        Platform positions [m].

    Returns
    -------
    ndarray, shape (K, 3)
    """
    y = np.asarray(y, dtype=float).reshape(-1, 2)
    rel = y[:, None, :] - geom.p0[None]  # (K, 3, 2)
    b = np.einsum("kij,ij->ki", rel, geom.n)
    disc = geom.length**2 - b**2
    if not np.all(disc > 0.0):
        k = int(np.flatnonzero(~np.all(disc > 0.0, axis=1))[0])
        raise WorkspaceError(f"platform position ({y[k, 0]:.4f}, {y[k, 1]:.4f}) m is out of reach of an arm")
    u = (-np.sqrt(disc))[..., None] * geom.e + b[..., None] * geom.n  # L u, as in leg_state
    jq = u / np.einsum("kij,ij->ki", u, geom.e)[..., None]  # rows u / (u . e): the length cancels
    n = np.cross(jq[:, :, 0], jq[:, :, 1])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def inverse_kinematics(geom: Geometry, y: np.ndarray) -> np.ndarray:
    """Drive positions q (3,) [m] for the platform position y (2,) [m]."""
    return leg_state(geom, y).q


def joint_coordinates(geom: Geometry, y: np.ndarray, legs: LegState | None = None) -> np.ndarray:
    """Every joint coordinate s (nq,) of the cut tree for the platform position y (2,) [m]."""
    legs = leg_state(geom, y) if legs is None else legs
    s = np.zeros(geom.nq)
    s[geom.qadr_drive] = legs.q
    s[geom.qadr_arm] = legs.phi - geom.phi_offset
    s[geom.qadr_platform] = np.asarray(y, dtype=float) - geom.platform_offset
    return s


def drive_jacobian(geom: Geometry, y: np.ndarray, legs: LegState | None = None) -> np.ndarray:
    """Drive Jacobian J = dq/dy, shape (3, 2): row i is ``u_i^T / (u_i . e_i)``."""
    legs = leg_state(geom, y) if legs is None else legs
    ue = np.einsum("ij,ij->i", legs.u, geom.e)
    return legs.u / ue[:, None]


def leg_jacobians(geom: Geometry, legs: LegState) -> tuple[np.ndarray, np.ndarray]:
    """Rows of R = ds/dy for the drives and the arms.

    From the tip velocity ``y' = q' e + L phi' u_perp``: ``q' = (u . y') / (u . e)`` and
    ``phi' = (u_perp . y' - q' (u_perp . e)) / L``.

    Returns
    -------
    jq : ndarray, shape (3, 2)
        dq/dy [-] (the drive Jacobian).
    jphi : ndarray, shape (3, 2)
        dphi/dy [rad/m].
    """
    up = _perp(legs.u)
    ue = np.einsum("ij,ij->i", legs.u, geom.e)
    upe = np.einsum("ij,ij->i", up, geom.e)
    jq = legs.u / ue[:, None]
    jphi = (up - upe[:, None] * jq) / geom.length[:, None]
    return jq, jphi


def conditioning(geom: Geometry, y: np.ndarray, legs: LegState | None = None) -> float:
    """Singularity measure in [0, 1]: inverse condition number of the drive Jacobian.

    It tends to 0 both when an arm becomes perpendicular to its guide (a row of J grows without
    bound) and when the arms become parallel to each other (J loses rank).
    """
    sv = np.linalg.svd(drive_jacobian(geom, y, legs), compute_uv=False)
    return float(sv[-1] / sv[0])


def check_workspace(geom: Geometry, y: np.ndarray, what: str = "target") -> None:
    """Raise ``WorkspaceError`` unless y is reachable, within the drive limits and well conditioned.

    Parameters
    ----------
    geom : Geometry
    y : array_like, shape (2,)
        Platform position [m].
    what : str
        Name of the position in the message (for example ``"reference sample 120"``).
    """
    y = np.asarray(y, dtype=float)
    if y.shape != (2,) or not np.all(np.isfinite(y)):
        raise WorkspaceError(f"{what} must be a finite platform position (x, z) in m, got {y!r}")
    where = f"{what} ({y[0]:.4f}, {y[1]:.4f}) m"
    try:
        legs = leg_state(geom, y)
    except WorkspaceError:
        raise WorkspaceError(f"{where} is outside the workspace: an arm cannot reach it") from None
    lo, hi = geom.drive_range[:, 0] + LIMIT_MARGIN, geom.drive_range[:, 1] - LIMIT_MARGIN
    for i in range(3):
        if not lo[i] <= legs.q[i] <= hi[i]:
            raise WorkspaceError(
                f"{where} is outside the workspace: drive{i + 1} would be at {legs.q[i]:.4f} m, "
                f"beyond its range [{lo[i]:.4f}, {hi[i]:.4f}] m"
            )
    c = conditioning(geom, y, legs)
    if c < MIN_CONDITIONING:
        raise WorkspaceError(
            f"{where} is outside the workspace: too close to a singularity "
            f"(conditioning {c:.3f} < {MIN_CONDITIONING})"
        )


#: Largest arm-length residual [m] of forward kinematics from three drive positions that still
#: counts as one platform position (calibration errors of the arms stay well below it).
FK_MISS_LIMIT = 0.05


def forward_kinematics(geom: Geometry, q: np.ndarray, tol: float = 1e-13, max_iter: int = 20) -> np.ndarray:
    """Platform position from three (redundant) drive positions.

    Least squares over the three legs, residuals ``|y - c_i(q_i)| - L_i``, by Gauss-Newton from
    the closed-form start: subtracting the circle equations ``|y - c_i|^2 = L_i^2`` pairwise gives
    linear equations in y (the radical centre of the three circles), exact when the legs agree.

    Parameters
    ----------
    geom : Geometry
    q : array_like, shape (3,)
        Drive positions [m].

    Returns
    -------
    ndarray, shape (2,)
        Platform position (x, z) [m].

    Raises
    ------
    NumericalError
        If the drive positions are not finite or the iteration does not converge.
    WorkspaceError
        If no platform position fits the three drive positions within ``FK_MISS_LIMIT``.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (3,) or not np.all(np.isfinite(q)):
        raise NumericalError(f"forward kinematics needs 3 finite drive positions, got {q!r}")
    c = geom.p0 + q[:, None] * geom.e
    sq = np.einsum("ij,ij->i", c, c) - geom.length**2
    a = 2.0 * (c[1:] - c[0])
    rhs = sq[1:] - sq[0]
    y = np.linalg.solve(a, rhs)
    for _ in range(max_iter):
        d = y[None, :] - c
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        r = dist - geom.length
        jac = d / dist[:, None]
        step = np.linalg.solve(jac.T @ jac, -(jac.T @ r))
        y = y + step
        if np.linalg.norm(step) < tol:
            break
    if not np.all(np.isfinite(y)):
        raise NumericalError(f"forward kinematics did not converge for drive positions {q}")
    d = y[None, :] - c
    miss = float(np.max(np.abs(np.sqrt(np.einsum("ij,ij->i", d, d)) - geom.length)))
    if miss > FK_MISS_LIMIT:  # no platform position closes all three loops: impossible drive positions
        raise WorkspaceError(f"drive positions {q} m are impossible together: the arms miss the nearest platform "
                             f"position by up to {miss * 1e3:.1f} mm")
    return y


class ForwardKinematics:
    """``forward_kinematics`` for one geometry, compiled where the kernels are built (the plant's
    platform sensor).

    ``sliding_star.controllers._kernels.ForwardKinematics`` runs the same method (the radical centre of the
    three circles as the start, then Gauss-Newton on the residuals ``|y - c_i| - L_i`` with the
    2x2 normal equations solved in closed form, until the step is below ``tol``);
    ``forward_kinematics`` is its reference and runs where the kernel is missing or declines.

    Parameters
    ----------
    geom : Geometry
    tol : float
        Step size at which the iteration stops [m].
    max_iter : int
        Largest number of Gauss-Newton steps.
    """

    def __init__(self, geom: Geometry, tol: float = 1e-13, max_iter: int = 20) -> None:
        self.geometry = geom
        self.tol, self.max_iter = float(tol), int(max_iter)
        #: The compiled iteration, or None (not built).
        self.kernel = None
        if kernels is not None:
            self.kernel = kernels.ForwardKinematics(p0=geom.p0, e=geom.e, length=geom.length, tol=self.tol,
                                                    max_iter=self.max_iter)

    def __reduce__(self):
        # The compiled kernel does not pickle; rebuild from the geometry.
        return (ForwardKinematics, (self.geometry, self.tol, self.max_iter))

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """Platform position (2,) [m] from drive positions q (3,) [m]; see ``forward_kinematics``."""
        if self.kernel is not None:
            try:
                y = self.kernel(q)
            except (TypeError, ValueError):
                y = None  # not three numbers: the reference below reports it
            if y is not None:
                return y
        return forward_kinematics(self.geometry, q, self.tol, self.max_iter)
