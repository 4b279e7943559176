"""Closing the loops of the generic model (``sliding_star.model.mjcf_model``): Newton's method on
MuJoCo's loop residuals f(s) = 0 (``efc_pos``) and Jacobian Phi_s (``efc_J``), eq. (1) of
"Predictive Control of Redundant Parallel Robots and Trajectory Planning".

A ``LoopClosure`` owns one MjData: the model keeps one for its evaluations, one for the
workspace check and one for the forward kinematics, so that none moves the data or the warm
starts another works from. The calls are written for the controllers' rate (a few
microseconds each): index arrays into MuJoCo's flat ``efc_J`` made once, LAPACK called
directly, and, where the model has no contacts, tendons or flexes, MuJoCo's position stage
cut to what the loops need (kinematics, com frames, constraints; the mass matrix on demand).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import sub

import mujoco
import numpy as np
from scipy.linalg import lapack

from sliding_star.errors import NumericalError, WorkspaceError
from sliding_star.model.terms import SINGULAR_GAIN, solve_checked
from sliding_star.model.kinematics import FK_MISS_LIMIT

#: Loop residual below which Newton's method stops [m or rad].
CLOSURE_TOLERANCE = 1e-13
#: Largest number of Newton iterations for a configuration.
MAX_NEWTON_ITERATIONS = 50
#: Largest number of Newton updates of a warm start.
MAX_WARM_ITERATIONS = 8
#: Step of the forward kinematics' Gauss-Newton iteration at which it stops [m or rad].
STEP_TOLERANCE = 1e-13
#: Step of the central difference of Phi_s along s' (loops closed by welds or joint equalities),
#: in coordinate units [m or rad].
JACOBIAN_STEP = 1e-3
#: Largest coordinate change [m or rad] from a solved configuration for which the loop closure
#: starts from it (``sliding_star.model.mjcf_model``: warm start).
WARM_RADIUS = 0.02


@dataclass(slots=True)
class Closure:
    """A closed configuration kept for warm starts: y (k,), s (nv,), R (nv, k), the
    pseudo-inverse of Phi_s's other columns (non-square systems only, else None) and the drive
    Jacobian J (nu, k)."""

    y: np.ndarray
    s: np.ndarray
    r: np.ndarray
    inverse: np.ndarray | None
    jac: np.ndarray


def light_position_stage(model: mujoco.MjModel) -> bool:
    """Whether the loops need only MuJoCo's kinematics, com frames and constraints (no contacts,
    tendons or flexes: nothing else of the position stage changes efc_pos or efc_J)."""
    no_contacts = bool(model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)) or \
        not np.any(model.geom_contype | model.geom_conaffinity)
    return no_contacts and model.ntendon == 0 and model.nflex == 0


class LoopClosure:
    """Newton's method on the loops of ``model`` with its own MjData.

    Parameters
    ----------
    model : mujoco.MjModel
    rows : ndarray of int, shape (m,)
        The kept (not identically zero) equality rows of efc_J.
    platform, drive : ndarray of int
        qpos indices of the platform coordinates (k,) and of the drive joints (nu,).
    ne : int
        Number of equality rows MuJoCo makes.
    home : ndarray, shape (nq,), optional
        Where a closure without a guess starts (default ``qpos0``).
    """

    def __init__(self, model: mujoco.MjModel, rows: np.ndarray, platform: np.ndarray, drive: np.ndarray,
                 ne: int, home: np.ndarray | None = None) -> None:
        self.model, self.data = model, mujoco.MjData(model)
        self.home = np.array(model.qpos0 if home is None else home, dtype=float)
        self._ne, self._rows, self._platform, self._drive = ne, rows, platform, drive
        nv = model.nv
        others = np.ones(nv, dtype=bool)
        others[platform] = False
        self.other = np.flatnonzero(others)
        self.square = rows.size == self.other.size
        self.light = light_position_stage(model)
        # Flat indices into efc_J: Phi_s's other columns transposed (a Fortran-ordered Phi_o for
        # LAPACK without a copy), its platform columns, and its columns in the order [free | drive].
        self._flat_other_t = (rows[:, None] * nv + self.other[None, :]).T.copy()
        self._flat_platform = rows[:, None] * nv + platform[None, :]
        self._free = np.setdiff1d(np.arange(nv), drive)
        self._flat_fk = rows[:, None] * nv + np.concatenate([self._free, drive])[None, :]
        self._r_template = np.zeros((nv, platform.size))
        self._r_template[platform] = np.eye(platform.size)
        self._drive_other = np.searchsorted(self.other, drive)  # the drive rows among the other coordinates
        self._gear = model.actuator_gear[:, 0].copy()[:, None]
        self._fk_last: tuple | None = None  # forward kinematics: the last solution and its ds/dq
        self._site_rows = _site_rows(model, rows)
        self._gain_template = np.zeros((nv, drive.size))
        self._gain_template[drive, np.arange(drive.size)] = 1.0
        self._qpos, self._site_xpos = self.data.qpos, self.data.site_xpos
        self.recent: list[Closure] = []

    def position(self, s: np.ndarray) -> mujoco.MjData:
        """MjData after what MuJoCo's position stage computes for the loops at configuration s."""
        m, d = self.model, self.data
        d.qpos[:] = s
        if self.light:
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_makeConstraint(m, d)
        else:
            mujoco.mj_fwdPosition(m, d)
        if d.ne != self._ne:
            raise NumericalError(f"MuJoCo made {d.ne} equality rows, expected {self._ne}")
        return d

    def site_residual(self, s: np.ndarray) -> np.ndarray:
        """The kept loop residuals (m,) at s from MuJoCo's kinematics alone (loops closed by
        ``<connect>`` between sites: the residual is the difference of the two sites)."""
        self._qpos[:] = s
        mujoco.mj_kinematics(self.model, self.data)
        first, second = self._site_rows
        return self._site_xpos.take(first) - self._site_xpos.take(second)

    def mass_stage(self) -> None:
        """The mass matrix at the data's configuration (a light position stage leaves it out)."""
        if self.light:
            mujoco.mj_makeM(self.model, self.data)

    def phi_other(self) -> np.ndarray:
        """Phi_s's columns of the non-platform coordinates (m, nv - k) at the data's configuration."""
        return self.data.efc_J.take(self._flat_other_t).T

    def phi_platform(self) -> np.ndarray:
        """Phi_s's platform columns (m, k) at the data's configuration."""
        return self.data.efc_J.take(self._flat_platform)

    def null_space(self, inverse: np.ndarray | None) -> np.ndarray:
        """R = ds/dy (nv, k), eq. (2), from the (pseudo-)inverse of Phi_s's other columns, or
        (square systems, ``inverse`` None) by one LU solve: s_o' = -Phi_o^-1 Phi_y y'; a
        singular configuration is reported."""
        if inverse is None:
            x, info = lapack.dgesv(self.phi_other(), self.phi_platform())[2:]
            if info != 0:
                raise NumericalError("null space of the loop-closure Jacobian: singular configuration")
        else:
            x = inverse @ self.phi_platform()
        gain = float(np.abs(x).max())  # also catches NaN
        if not gain <= SINGULAR_GAIN:
            raise NumericalError(f"null space of the loop-closure Jacobian: singular configuration (gain {max(gain, 1.0):.3g})")
        r = self._r_template.copy()
        r[self.other] = -x
        return r

    def drive_jacobian(self, r: np.ndarray) -> np.ndarray:
        """J (nu, k) with R^T T = J^T: the drive rows of R times each drive's gear."""
        return r[self._drive] * self._gear

    def near(self, y: np.ndarray, guess: np.ndarray | None) -> tuple[Closure | None, float]:
        """The nearest in y of the recent configurations within ``WARM_RADIUS`` of y (and of
        the guess, if one is given) and its distance, or (None, ``WARM_RADIUS``)."""
        best, nearest, yl = WARM_RADIUS, None, y.tolist()
        gl = None if guess is None else np.asarray(guess, dtype=float).tolist()
        for p in self.recent:
            distance = max(map(abs, map(sub, yl, p.y.tolist())))
            if distance <= best and (gl is None or max(map(abs, map(sub, gl, p.s.tolist()))) <= WARM_RADIUS):
                best, nearest = distance, p
        return nearest, best

    def remember(self, point: Closure, replaces: Closure | None, keep: int) -> None:
        """Put a configuration at the front of the recent ones, in the place of the one it continued."""
        self.recent = [point] + [p for p in self.recent if p is not replaces][: keep - 1]

    def closed(self, y: np.ndarray, guess: np.ndarray | None, near: Closure | None) -> tuple[np.ndarray, bool]:
        """Joint coordinates of y with the loops closed (the data left there), and whether they
        continue the recent configuration ``near`` (warm start); a guess near it (such as the
        ``s`` of the last evaluation) is on its branch and takes it too."""
        if near is not None:
            s = near.s + near.r @ (y - near.y)  # first-order prediction along R = ds/dy
            s[self._platform] = y
            s = self._warm_newton(s, near.inverse)
            if s is not None:
                return s, True
        s = np.array(self.home if guess is None else guess, dtype=float)
        s[self._platform] = y
        return self._close_loops(s, "platform position"), guess is None

    def _warm_newton(self, s: np.ndarray, inverse: np.ndarray | None) -> np.ndarray | None:
        """Newton's method on f(s) = 0 over the non-platform coordinates from a predicted start
        near a solved configuration: s closed (the data left there), or None if the residual
        does not halve at every update. The Jacobian is MuJoCo's at each iterate (a square
        system, the usual case), or else the nearby configuration's pseudo-inverse ``inverse``
        (simplified Newton)."""
        rows, free, last = self._rows, self.other, math.inf
        for _ in range(MAX_WARM_ITERATIONS):
            d = self.position(s)
            res = d.efc_pos.take(rows)  # the kept rows lie among the first ne
            worst = float(np.abs(res).max())
            if not worst < 0.5 * last:  # also catches NaN
                return None
            if worst <= CLOSURE_TOLERANCE:
                return s
            if self.square:
                step, info = lapack.dgesv(self.phi_other(), res)[2:]
                if info != 0:
                    return None
            else:
                step = inverse @ res
            s[free] -= step
            last = worst
        return None

    def _close_loops(self, s: np.ndarray, label: str) -> np.ndarray:
        """Newton's method on f(s) = 0 over the non-platform coordinates, the platform's held
        fixed at s; ``label`` names them in error messages. Leaves the data at the result."""
        free, fixed = self.other, self._platform
        for _ in range(MAX_NEWTON_ITERATIONS):
            d = self.position(s)
            res = d.efc_pos.take(self._rows)
            if not np.all(np.isfinite(res)):
                raise NumericalError(f"{label} {s[fixed]}: non-finite loop residual")
            if np.abs(res).max() <= CLOSURE_TOLERANCE:
                return s
            try:
                s[free] -= solve_checked(self.phi_other(), res, label)
            except NumericalError:
                raise NumericalError(f"{label} {s[fixed]}: singular configuration") from None
        raise NumericalError(f"{label} {s[fixed]}: the loops do not close (residual "
                             f"{np.abs(res).max():.3g}) - out of reach or singular")

    def inverse_other(self) -> np.ndarray | None:
        """The inverse of Phi_s's other columns (square systems) or their pseudo-inverse."""
        if not self.square:
            return np.linalg.pinv(self.phi_other())
        lu, piv, info = lapack.dgetrf(self.phi_other())
        if info == 0:
            inverse, info = lapack.dgetri(lu, piv)  # non-finite entries: caught by null_space's gain
        if info != 0:
            raise NumericalError("null space of the loop-closure Jacobian: singular configuration")
        return inverse

    def forward(self, q: np.ndarray, guess: np.ndarray | None) -> np.ndarray:
        """Joint coordinates s (nv,) of drive positions q (nu,) by Gauss-Newton on the loop
        residuals (``GenericModel.forward_configuration``).

        Long: the warm start, the iteration and its three failure reports in one loop.
        """
        nf = self._free.size
        free, drive, last = self._free, self._drive, self._fk_last
        if guess is not None and last is not None and \
                max(map(abs, map(sub, np.asarray(guess, dtype=float).tolist(), last[0].tolist()))) <= WARM_RADIUS:
            s = last[0] + last[1] @ (q - last[2])  # first-order prediction along ds/dq
        else:
            s = np.array(self.home if guess is None else guess, dtype=float)
        s[drive] = q
        factor = None  # the LU of the last full iteration's normal equations, if the next may reuse it
        for iteration in range(MAX_NEWTON_ITERATIONS):
            if factor is None:
                d = self.position(s)
                res = d.efc_pos.take(self._rows)
                phi = d.efc_J.take(self._flat_fk)  # columns [free | drive]
                jt = phi[:, :nf].T
                lhs = jt @ phi  # [J^T J | J^T Phi_q] of the Gauss-Newton normal equations
                lu, piv, step, info = lapack.dgesv(lhs[:, :nf], jt @ res)
            else:  # confirm (or go on) with the last Jacobian: the kinematics alone, no new factorization
                res = self.site_residual(s)
                step, info = lapack.dgetrs(lu, piv, jt @ res)
            factor = None if factor is not None or self._site_rows is None else True
            size = float(np.abs(step).max())
            if info != 0 or not size <= SINGULAR_GAIN:
                if not np.all(np.isfinite(res)):
                    raise NumericalError(f"drive positions {q}: non-finite loop residual")
                raise NumericalError(f"drive positions {q}: singular configuration")
            s[free] -= step
            if size <= STEP_TOLERANCE:
                miss = float(np.abs(res).max())
                if miss > FK_MISS_LIMIT:
                    raise WorkspaceError(f"drive positions {q} are impossible together: the loops miss "
                                         f"closing by up to {miss * 1e3:.1f} mm")
                if iteration == 0 and last is not None and guess is not None:
                    gain = last[1]  # the prediction was right: ds/dq serves again (it only steers the start)
                else:
                    gain = self._gain_template.copy()  # ds/dq: identity drive rows
                    gain[free] = -lapack.dgetrs(lu, piv, lhs[:, nf:])[0]
                    if not float(np.abs(gain).max()) <= SINGULAR_GAIN:
                        raise NumericalError(f"drive positions {q}: singular configuration")
                self._fk_last = (s.copy(), gain, q.copy())
                return s
        raise NumericalError(f"drive positions {q}: the loops do not close - out of reach or singular")


def _site_rows(model: mujoco.MjModel, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Flat indices into site_xpos (nsite, 3) of the two sites of each kept residual row, when
    every active equality is a ``<connect>`` between sites (3 rows each, first minus second);
    else None."""
    pairs = []
    for e in range(model.neq):
        if not model.eq_active0[e]:
            continue
        if int(model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_CONNECT) or \
                int(model.eq_objtype[e]) != int(mujoco.mjtObj.mjOBJ_SITE):
            return None
        pairs.append((int(model.eq_obj1id[e]), int(model.eq_obj2id[e])))
    sites = np.array(pairs, dtype=int).reshape(-1, 2)
    equality, axis = rows // 3, rows % 3
    return 3 * sites[equality, 0] + axis, 3 * sites[equality, 1] + axis
