"""What the plant reads off MuJoCo's state besides the drives: the loop closure of every equality
and a user file's outputs taken from a site.

``LoopGauge`` measures the loop closure at every physics step: the largest gap of a ``connect``
or ``weld`` [m] (and the residual of a ``joint`` equality, in its joint's unit). Where every loop
is a ``connect`` between two sites (the family's robots) it reads the site positions on floats;
otherwise it has MuJoCo make the equality rows at the current kinematics (``efc_pos``) and takes
each loop's gap from them on floats (the plant's compiled period repeats both to the bit).

``OutputBody`` keeps the coordinates of a user file's output body
(``sliding_star.builders.user_mjcf``) at the output site's: the plant simulates the file's own
mechanism with the output equality switched off, and after each step (and at a reset) sets the
output body's position, turns and velocities from the site's pose and velocity, so that the
platform coordinates y are read from qpos as for any robot.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from sliding_star.builders.user_mjcf import OUTPUT_BODY
from sliding_star.model.mjcf_model import EQUALITY_ROWS

__all__ = ["LoopGauge", "OutputBody"]

_CONNECT, _WELD, _SITE = int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD), int(mujoco.mjtObj.mjOBJ_SITE)


class LoopGauge:
    """The loop closure of a model's active equalities, but the output body's (module docstring).

    Parameters
    ----------
    model : mujoco.MjModel
    data : mujoco.MjData
        The plant's data (its kinematics current when ``__call__`` is).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self.data = model, data
        output = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, OUTPUT_BODY)
        self._active = [e for e in range(model.neq) if model.eq_active0[e]]
        self._loops = [e for e in self._active if e != output]
        self._pairs = None
        if all(int(model.eq_type[e]) == _CONNECT and int(model.eq_objtype[e]) == _SITE for e in self._loops):
            #: Site ids of the two connected points of each loop (the fast path).
            self._pairs = [(int(model.eq_obj1id[e]), int(model.eq_obj2id[e])) for e in self._loops]
        # rows of each loop among the active equalities' rows (the output equality is off in the plant)
        rows, start, measured = [], 0, set(self._loops)
        for e in self._active if output < 0 else self._loops:
            n = EQUALITY_ROWS.get(int(model.eq_type[e]), 0)
            if e in measured:
                rows.append((start, n, int(model.eq_type[e])))
            start += n
        self._rows = rows
        self._site_xpos = data.site_xpos

    @property
    def pairs(self) -> list[tuple[int, int]] | None:
        """The two site ids of each loop where every loop is a connect between sites, else None."""
        return self._pairs

    @property
    def rows(self) -> list[tuple[int, int, int]]:
        """Each loop's (first row, number of rows, equality type) among MuJoCo's equality rows."""
        return list(self._rows)

    def __call__(self) -> float:
        """The largest loop gap [m] (joint equalities: their residual) at the current kinematics."""
        if self._pairs is not None:
            xpos, worst = self._site_xpos.tolist(), 0.0
            for a, b in self._pairs:
                ax, ay, az = xpos[a]
                bx, by, bz = xpos[b]
                dx, dy, dz = ax - bx, ay - by, az - bz
                d = dx * dx + dy * dy + dz * dz
                if d > worst:
                    worst = d
            return math.sqrt(worst)
        m, d = self.model, self.data
        mujoco.mj_comPos(m, d)
        mujoco.mj_makeConstraint(m, d)
        pos, worst = d.efc_pos, 0.0
        for start, n, kind in self._rows:  # on floats, in the order the plant's C period repeats
            values = pos[start: start + n].tolist()
            if kind in (_CONNECT, _WELD):
                x, y, z = values[:3]
                gap = math.sqrt(x * x + y * y + z * z)
            else:
                gap = max((abs(v) for v in values), default=0.0)
            if gap > worst:
                worst = gap
        return worst


class OutputBody:
    """A user file's output body kept at its site in the plant (module docstring), or inactive.

    Parameters
    ----------
    model : mujoco.MjModel
    data : mujoco.MjData
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self.data = model, data
        self.equality = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, OUTPUT_BODY)
        if self.equality < 0:
            return
        body = model.body(OUTPUT_BODY).id
        self._site, self._virtual_site = int(model.eq_obj1id[self.equality]), model.site(OUTPUT_BODY).id
        joints = range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
        self._qadr = np.array([model.jnt_qposadr[j] for j in joints])
        self._dof = np.array([model.jnt_dofadr[j] for j in joints])
        self._turns = self._qadr.size == 6  # x, y, z slides, then hinges about -y, x, z
        # the site's orientation at home in the output body's frame (the output site's quaternion)
        home = np.empty(9)
        mujoco.mju_quat2Mat(home, model.site_quat[self._virtual_site])
        self._home_rotation = home.reshape(3, 3)
        self._jac_site, self._jac_virtual = np.zeros((6, model.nv)), np.zeros((6, model.nv))
        others = np.ones(model.nv, dtype=bool)
        others[self._dof] = False
        self._others = np.flatnonzero(others)

    @property
    def active(self) -> bool:
        """Whether the model has an output body."""
        return self.equality >= 0

    def reset(self) -> None:
        """Switch the output equality off in the plant's data (after ``mj_resetData``)."""
        if self.active:
            self.data.eq_active[self.equality] = 0

    def sync(self) -> None:
        """Set the output body's coordinates and velocities from the site (its kinematics current)."""
        if not self.active:
            return
        m, d = self.model, self.data
        q = d.qpos
        q[self._qadr[:3]] = d.site_xpos[self._site]
        if self._turns:  # R = R_site R_home^T = A(phi) B(rx) C(rz): about -y, then x, then z
            r = d.site_xmat[self._site].reshape(3, 3) @ self._home_rotation.T
            q[self._qadr[3]] = -math.atan2(r[0, 2], r[2, 2])
            q[self._qadr[4]] = math.asin(max(-1.0, min(1.0, -r[1, 2])))
            q[self._qadr[5]] = math.atan2(r[1, 0], r[1, 1])
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        js, jv = self._jac_site, self._jac_virtual
        mujoco.mj_jacSite(m, d, js[:3], js[3:], self._site)
        mujoco.mj_jacSite(m, d, jv[:3], jv[3:], self._virtual_site)
        twist = js[:, self._others] @ d.qvel[self._others]
        rows = slice(None) if self._turns else slice(0, 3)
        d.qvel[self._dof] = np.linalg.lstsq(jv[rows][:, self._dof], twist[rows], rcond=None)[0]
