"""The Sliding Star model in independent coordinates, for the controllers and planners.

Physical coordinates s are the joint coordinates of the cut tree (three drives q, three arm
angles phi, the platform x, z); the loop closures f(s) = 0 tie them together; the independent
coordinates are the platform position y = (x, z). With R = ds/dy (a null-space basis of the
constraint Jacobian Phi_s whose platform rows are the identity), the equations of motion (1)

    M s'' - Phi_s^T lambda = g + T u,        f(s) = 0

become, multiplied by R^T (R^T Phi_s^T = 0) and with s'' = R y'' + R' y',

    R^T M R y'' + R^T M R' y' = R^T (g0 + g_r) + R^T T u                      (3)
    y'' = f(y, y') + g(y) F,   F = R^T g_r + R^T T u = F_g + F_tau             (4), (5)

Everything is computed in closed form from a ``Geometry`` read off a *nominal* MJCF: the model
never sees the plant's state. ``R^T T`` is the transposed drive Jacobian J^T = (dq/dy)^T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sliding_star import kinematics as kin
from sliding_star.compiled import kernels
from sliding_star.errors import WorkspaceError
from sliding_star.kinematics import Geometry, LegState
from sliding_star.mjcf import load_model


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


class RobotModel:
    """Dynamics of the Sliding Star in the platform coordinates y = (x, z).

    Parameters
    ----------
    geometry : Geometry
        Kinematic and inertial parameters, usually ``Geometry.from_model`` of the nominal MJCF.
    """

    def __init__(self, geometry: Geometry) -> None:
        self.geometry = geometry
        g = geometry
        # Per-leg inertia in the leg coordinates (q, phi), eq. (1): M_qq, and the arm terms.
        self._m_qq = g.m_carriage + g.m_arm + g.armature_drive
        rx, rz = g.arm_com[:, 0], g.arm_com[:, 1]
        self._m_pp = g.m_arm * (rx**2 + rz**2) + g.arm_inertia + g.armature_arm
        self._m_plat = g.m_platform + g.armature_platform
        # Per-leg constants of the one-pass evaluation (``evaluate``) as Python floats.
        grav = g.gravity
        self._leg_consts = tuple(
            (
                float(g.p0[i, 0]), float(g.p0[i, 1]), float(g.e[i, 0]), float(g.e[i, 1]), float(g.length[i]),
                float(g.arm_com[i, 0]), float(g.arm_com[i, 1]), float(g.m_arm[i]),
                float(self._m_qq[i]), float(self._m_pp[i]),
                float((g.m_carriage[i] + g.m_arm[i]) * (g.e[i] @ grav)),
            )
            for i in range(3)
        )
        self._plat_consts = (
            float(self._m_plat[0]), float(self._m_plat[1]),
            float(g.m_platform * grav[0]), float(g.m_platform * grav[1]),
            float(grav[0]), float(grav[1]),
        )
        #: ``evaluate`` compiled (``sliding_star._kernels.Model``), or None if not built.
        self.kernel = kernels.Model(self._leg_consts, self._plat_consts) if kernels is not None else None

    def __reduce__(self):
        # The compiled kernel does not pickle; the model is rebuilt from its geometry.
        return (RobotModel, (self.geometry,))

    @classmethod
    def from_mjcf(cls, path: str | Path | None = None) -> "RobotModel":
        """The nominal model of an MJCF file (default: the shipped robot)."""
        return cls(Geometry.from_model(load_model(path)))

    # ----------------------------------------------------------------------------- kinematics
    def inverse_kinematics(self, y: np.ndarray) -> np.ndarray:
        """Drive positions q (3,) [m] for the platform position y (2,) [m]."""
        return kin.inverse_kinematics(self.geometry, y)

    def joint_coordinates(self, y: np.ndarray) -> np.ndarray:
        """All joint coordinates s (nq,) in MuJoCo's qpos order for the platform position y."""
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
        m[d, d] = self._m_qq
        m[a, a] = self._m_pp
        m[d, a] = m_qp
        m[a, d] = m_qp
        m[p, p] = self._m_plat
        return m

    def gravity_vector(self, y: np.ndarray) -> np.ndarray:
        """g_r(s) (nq,): generalised gravity forces of the cut tree, eq. (3) [N, N m]."""
        g = self.geometry
        legs = kin.leg_state(g, y)
        _, w, _ = self._leg_inertia(legs)
        out = np.zeros(g.nq)
        out[g.qadr_drive] = (g.m_carriage + g.m_arm) * (g.e @ g.gravity)
        out[g.qadr_arm] = g.m_arm * (w @ g.gravity)
        out[g.qadr_platform] = g.m_platform * g.gravity
        return out

    def _reduced(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R^T M R (2, 2), R^T (g0 - M R' y') (2,) and F_g (2,) in one pass over the legs."""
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
        h_q = g0_q - (self._m_qq * qdd0 + m_qp * phidd0)
        h_p = -(m_qp * qdd0 + self._m_pp * phidd0)
        jq, jp = t.jq, t.jphi
        mr = (
            np.einsum("ia,i,ib->ab", jq, self._m_qq, jq)
            + np.einsum("ia,i,ib->ab", jq, m_qp, jp)
            + np.einsum("ia,i,ib->ab", jp, m_qp, jq)
            + np.einsum("ia,i,ib->ab", jp, self._m_pp, jp)
            + np.diag(self._m_plat)
        )
        h = jq.T @ h_q + jp.T @ h_p
        # F_g = R^T g_r, eq. (4).
        fg = jq.T @ ((g.m_carriage + g.m_arm) * (g.e @ g.gravity)) + jp.T @ (g.m_arm * (w @ g.gravity))
        fg = fg + g.m_platform * g.gravity
        return mr, h, fg

    def evaluate(self, y: np.ndarray) -> "ModelTerms":
        """Everything the controllers need at the platform position y, in one pass.

        Closed form in scalar arithmetic over the three legs (no small numpy arrays): the same
        quantities as ``leg_terms``, ``reduced_mass``, ``dynamics``, ``gravity_force`` and
        ``distribute`` (which stay the straightforward reference, compared in
        ``tests/test_fast_path.py``), to rounding.

        Parameters
        ----------
        y : array_like, shape (2,)
            Platform position (x, z) [m].

        Returns
        -------
        ModelTerms

        Raises
        ------
        WorkspaceError
            If an arm cannot reach the platform point.
        """
        x, z = float(y[0]), float(y[1])
        sqrt = math.sqrt
        q, jq, jphi, kv = [], [], [], []
        m11 = m12 = m22 = 0.0
        fg0, fg1 = 0.0, 0.0
        grav_x, grav_z = self._plat_consts[4], self._plat_consts[5]
        for i, (p0x, p0z, ex, ez, length, rx, rz, m_a, m_qq, m_pp, gq) in enumerate(self._leg_consts):
            # Closed-form inverse kinematics (kinematics.leg_state): y - p0 = a e + b n, n = perp(e).
            relx, relz = x - p0x, z - p0z
            a = relx * ex + relz * ez
            b = -relx * ez + relz * ex
            disc = length * length - b * b
            if not disc > 0.0:
                kin.leg_state(self.geometry, np.array([x, z]))  # raises the WorkspaceError
                raise WorkspaceError(f"platform position ({x:.4f}, {z:.4f}) m is out of reach of arm {i + 1}")
            root = sqrt(disc)
            q.append(a + root)
            ux = (-root * ex - b * ez) / length
            uz = (-root * ez + b * ex) / length
            upx, upz = -uz, ux  # u_perp
            ue = ux * ex + uz * ez
            upe = upx * ex + upz * ez
            # Rows of R, eq. (2): dq/dy = u / (u.e), dphi/dy = (u_perp - (u_perp.e) dq/dy) / L.
            jqx, jqz = ux / ue, uz / ue
            jpx, jpz = (upx - upe * jqx) / length, (upz - upe * jqz) / length
            # Arm com offset r and w = dr/dphi; M_q,phi = m_a e.w, eq. (1).
            rpx, rpz = rx * ux + rz * upx, rx * uz + rz * upz
            wx, wz = rx * upx - rz * ux, rx * upz - rz * uz
            m_qp = m_a * (ex * wx + ez * wz)
            # R^T M R, eq. (3).
            m11 += m_qq * jqx * jqx + 2.0 * m_qp * jqx * jpx + m_pp * jpx * jpx
            m12 += m_qq * jqx * jqz + m_qp * (jqx * jpz + jpx * jqz) + m_pp * jpx * jpz
            m22 += m_qq * jqz * jqz + 2.0 * m_qp * jqz * jpz + m_pp * jpz * jpz
            # R^T (g0 - M R' y') per leg is phi'^2 times a fixed vector (``_reduced``):
            # q''0 = L phi'^2 / (u.e), phi''0 = -phi'^2 (u_perp.e)/(u.e), c_q = m_a (e.r) phi'^2.
            qdd = length / ue
            pdd = -upe / ue
            cq = m_a * (ex * rpx + ez * rpz) - (m_qq * qdd + m_qp * pdd)
            cp = -(m_qp * qdd + m_pp * pdd)
            kv.append((jqx * cq + jpx * cp, jqz * cq + jpz * cp))
            # F_g = R^T g_r, eq. (4).
            ga = m_a * (wx * grav_x + wz * grav_z)
            fg0 += jqx * gq + jpx * ga
            fg1 += jqz * gq + jpz * ga
            jq.append((jqx, jqz))
            jphi.append((jpx, jpz))
        mp0, mp1, gp0, gp1 = self._plat_consts[:4]
        m11 += mp0
        m22 += mp1
        det = m11 * m22 - m12 * m12
        return ModelTerms(
            q=tuple(q), jq=tuple(jq), jphi=tuple(jphi), kv=tuple(kv),
            mass=(m11, m12, m22), g=(m22 / det, -m12 / det, m11 / det),
            fg=(fg0 + gp0, fg1 + gp1),
        )

    def inverse_kinematics_fast(self, y: np.ndarray) -> tuple[float, float, float]:
        """``inverse_kinematics`` on plain floats (the drive positions of ``evaluate``) [m].

        Raises
        ------
        WorkspaceError
            If an arm cannot reach the platform point.
        """
        x, z = float(y[0]), float(y[1])
        out = []
        for p0x, p0z, ex, ez, length, *_ in self._leg_consts:
            relx, relz = x - p0x, z - p0z
            b = -relx * ez + relz * ex
            disc = length * length - b * b
            if not disc > 0.0:
                return tuple(kin.inverse_kinematics(self.geometry, np.array([x, z])))  # raises
            out.append(relx * ex + relz * ez + math.sqrt(disc))  # q = a + sqrt(L^2 - b^2)
        return out[0], out[1], out[2]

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
            (R^T M R)^-1 R^T (g0 - M R' y') [m/s^2]; exactly zero when y' = 0.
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


@dataclass(frozen=True, slots=True)
class ModelTerms:
    """The model at one platform position y, from ``RobotModel.evaluate`` (plain floats).

    Attributes
    ----------
    q : tuple of 3 float
        Drive positions (inverse kinematics) [m].
    jq, jphi : tuple of 3 (float, float)
        Rows of R for the drives (J = dq/dy) [-] and the arms [rad/m], eq. (2).
    kv : tuple of 3 (float, float)
        ``R^T (g0 - M R' y') = sum_i kv_i (jphi_i . y')^2`` [kg m]: the velocity term of (3).
    mass : (float, float, float)
        R^T M R entries (11, 12, 22) [kg], eq. (3).
    g : (float, float, float)
        g(y) = (R^T M R)^-1 entries (11, 12, 22) [1/kg], eq. (5).
    fg : (float, float)
        F_g = R^T g_r [N], eq. (4).
    """

    q: tuple
    jq: tuple
    jphi: tuple
    kv: tuple
    mass: tuple
    g: tuple
    fg: tuple

    def f(self, v0: float, v1: float) -> tuple[float, float]:
        """f(y, y') of (5) at y' = (v0, v1) [m/s^2]: g(y) R^T (g0 - M R' y')."""
        h0 = h1 = 0.0
        for (px, pz), (k0, k1) in zip(self.jphi, self.kv):
            p = px * v0 + pz * v1
            p *= p
            h0 += k0 * p
            h1 += k1 * p
        g11, g12, g22 = self.g
        return g11 * h0 + g12 * h1, g12 * h0 + g22 * h1

    def distribute(self, f0: float, f1: float) -> tuple[float, float, float]:
        """Minimum-norm drive forces (3 floats) [N] for the resultant F [N], eq. (6)."""
        (a0, a1), (b0, b1), (c0, c1) = self.jq
        s11 = a0 * a0 + b0 * b0 + c0 * c0
        s12 = a0 * a1 + b0 * b1 + c0 * c1
        s22 = a1 * a1 + b1 * b1 + c1 * c1
        d0, d1 = f0 - self.fg[0], f1 - self.fg[1]
        det = s11 * s22 - s12 * s12
        l0 = (s22 * d0 - s12 * d1) / det  # (J^T J)^-1 (F - F_g)
        l1 = (s11 * d1 - s12 * d0) / det
        return a0 * l0 + a1 * l1, b0 * l0 + b1 * l1, c0 * l0 + c1 * l1

    def restricted(self, mask) -> "ModelTerms":
        """The same terms with the rows of J of drives with ``mask`` 0 zeroed (failed drives): the
        distribution (6) and the drive design then use the others only. f, g and F_g are those
        of the whole mechanism."""
        jq = tuple((jx * m, jz * m) for (jx, jz), m in zip(self.jq, (float(v) for v in mask)))
        return ModelTerms(q=self.q, jq=jq, jphi=self.jphi, kv=self.kv, mass=self.mass, g=self.g, fg=self.fg)

    def project_range(self, u0: float, u1: float, u2: float) -> tuple[float, float, float]:
        """J (J^T J)^-1 J^T u: the part of drive forces u that moves the platform."""
        (a0, a1), (b0, b1), (c0, c1) = self.jq
        s11 = a0 * a0 + b0 * b0 + c0 * c0
        s12 = a0 * a1 + b0 * b1 + c0 * c1
        s22 = a1 * a1 + b1 * b1 + c1 * c1
        d0 = a0 * u0 + b0 * u1 + c0 * u2
        d1 = a1 * u0 + b1 * u1 + c1 * u2
        det = s11 * s22 - s12 * s12
        l0 = (s22 * d0 - s12 * d1) / det
        l1 = (s11 * d1 - s12 * d0) / det
        return a0 * l0 + a1 * l1, b0 * l0 + b1 * l1, c0 * l0 + c1 * l1
