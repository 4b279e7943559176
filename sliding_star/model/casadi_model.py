"""The reduced model (5) and the force distribution (6) as CasADi functions, for other tools.

Optional: needs the extra ``casadi`` (``pip install -e '.[casadi]'``). The expressions are the
closed forms of ``sliding_star.model.closed_form.RobotModel`` (the same per-leg terms, written once more in
CasADi's symbolic types), built from a ``RobotModel``'s geometry and inertias, so an optimiser
(IPOPT through CasADi, do-mpc, acados) gets exact derivatives. ``tests/test_casadi.py`` holds
them to the numeric model to 1e-12 relative at random states.

::

    from sliding_star.model.casadi_model import CasadiModel
    cm = CasadiModel(RobotModel.from_mjcf())
    f, g = cm.reduced(y, yd)        # (5): y'' = f(y, y') + g(y) F
    ydd = cm.acceleration(y, yd, u) # (4), (5) with F = F_g + J^T u
    u = cm.distribution(y, F)       # (6)

Every function takes and returns column vectors (CasADi ``DM`` for numbers, ``SX``/``MX`` for
symbols); ``numpy`` arrays are accepted as arguments.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from sliding_star.model.closed_form import RobotModel

__all__ = ["CasadiModel"]


def _leg_terms(model: RobotModel, y: ca.SX, yd: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """R^T M R (2, 2), R^T (g0 - M R' y') (2,), F_g (2,) and J = dq/dy (3, 2), symbolically,
    by the per-leg closed forms of ``RobotModel._reduced`` (eqs. (2)-(4))."""
    g = model.geometry
    mr, h, fg = ca.SX(2, 2), ca.SX(2, 1), ca.SX(2, 1)
    jq_rows = []
    grav = ca.DM(g.gravity)
    for i in range(3):
        e, n = ca.DM(g.e[i]), ca.DM(g.n[i])
        length, rx, rz, m_arm = (float(v) for v in (g.length[i], g.arm_com[i, 0], g.arm_com[i, 1], g.m_arm[i]))
        m_qq, m_pp = float(model.m_qq[i]), float(model.m_pp[i])
        rel = y - ca.DM(g.p0[i])
        a, b = ca.dot(rel, e), ca.dot(rel, n)
        root = ca.sqrt(length**2 - b**2)  # inverse kinematics, outer branch (kinematics.leg_state)
        u = (-root * e + b * n) / length  # unit vector along the arm
        up = ca.vertcat(-u[1], u[0])
        ue, upe = ca.dot(u, e), ca.dot(up, e)
        jq = u / ue  # dq/dy (kinematics.leg_jacobians)
        jp = (up - upe * jq) / length  # dphi/dy
        r, w = rx * u + rz * up, rx * up - rz * u
        m_qp = m_arm * ca.dot(e, w)
        phid = ca.dot(jp, yd)
        qdd0 = length * phid**2 / ue  # R' y': s'' at y'' = 0
        phidd0 = -qdd0 * upe / length
        g0_q = m_arm * ca.dot(e, r) * phid**2  # minus the Coriolis and centrifugal force
        h_q = g0_q - (m_qq * qdd0 + m_qp * phidd0)
        h_p = -(m_qp * qdd0 + m_pp * phidd0)
        if float(model.damping[i]) != 0.0:  # the drive's viscous friction -b q'
            h_q = h_q - float(model.damping[i]) * ca.dot(jq, yd)
        mr += m_qq * (jq @ jq.T) + m_qp * (jq @ jp.T + jp @ jq.T) + m_pp * (jp @ jp.T)
        h += jq * h_q + jp * h_p
        fg += jq * ((float(g.m_carriage[i]) + m_arm) * ca.dot(e, grav)) + jp * (m_arm * ca.dot(w, grav))  # (4)
        jq_rows.append(jq.T)
    mr += ca.diag(ca.DM(model.platform_inertia))
    fg += float(g.m_platform) * grav
    return mr, h, fg, ca.vertcat(*jq_rows)


class CasadiModel:
    """CasADi functions of the reduced model of one ``RobotModel``.

    Parameters
    ----------
    model : RobotModel
        The nominal model whose geometry and inertias the functions embed as constants.

    Attributes
    ----------
    reduced : casadi.Function
        ``(y, yd) -> (f, g)``: (5), f (2,) [m/s^2] = (R^T M R)^-1 R^T (g0 - M R' y'), g (2, 2)
        [1/kg] = (R^T M R)^-1.
    acceleration : casadi.Function
        ``(y, yd, u) -> ydd`` (2,) [m/s^2] under drive forces u (3,) [N]: f + g (F_g + J^T u).
    distribution : casadi.Function
        ``(y, F) -> u`` (3,) [N]: (6), u = J (J^T J)^-1 (F - F_g) (includes gravity compensation).
    gravity_force : casadi.Function
        ``y -> F_g`` (2,) [N], (4).
    reduced_mass : casadi.Function
        ``y -> R^T M R`` (2, 2) [kg], (3).
    drive_jacobian : casadi.Function
        ``y -> J = dq/dy`` (3, 2).
    """

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        y, yd, u, force = ca.SX.sym("y", 2), ca.SX.sym("yd", 2), ca.SX.sym("u", 3), ca.SX.sym("F", 2)
        mr, h, fg, jac = _leg_terms(model, y, yd)
        det = mr[0, 0] * mr[1, 1] - mr[0, 1] * mr[1, 0]
        ginv = ca.vertcat(ca.horzcat(mr[1, 1], -mr[0, 1]), ca.horzcat(-mr[1, 0], mr[0, 0])) / det
        f = ginv @ h  # (5)
        self.reduced = ca.Function("reduced", [y, yd], [f, ginv], ["y", "yd"], ["f", "g"])
        self.acceleration = ca.Function("acceleration", [y, yd, u], [f + ginv @ (fg + jac.T @ u)],
                                        ["y", "yd", "u"], ["ydd"])
        jtj = jac.T @ jac
        jtj_inv = ca.vertcat(ca.horzcat(jtj[1, 1], -jtj[0, 1]), ca.horzcat(-jtj[1, 0], jtj[0, 0])) / (
            jtj[0, 0] * jtj[1, 1] - jtj[0, 1] * jtj[1, 0])
        self.distribution = ca.Function("distribution", [y, force], [jac @ (jtj_inv @ (force - fg))],
                                        ["y", "F"], ["u"])  # (6)
        self.gravity_force = ca.Function("gravity_force", [y], [fg], ["y"], ["F_g"])
        self.reduced_mass = ca.Function("reduced_mass", [y], [ca.substitute(mr, yd, ca.DM.zeros(2))], ["y"], ["M_y"])
        self.drive_jacobian = ca.Function("drive_jacobian", [y], [ca.substitute(jac, yd, ca.DM.zeros(2))], ["y"], ["J"])

    @staticmethod
    def numbers(value: ca.DM) -> np.ndarray:
        """A CasADi result as a numpy array (vectors flat: (2,), (3,); matrices 2-D)."""
        a = np.array(value, dtype=float)
        return a.reshape(-1) if 1 in a.shape else a
