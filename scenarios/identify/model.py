"""The unknowns of an identification and the regressor of the dynamics in them.

The plant parameters a scenario's ``[plant]`` keys describe enter the robot's dynamics in two
ways. The inertial parameters (``payload``, the mass scales) and the drive friction
(``viscous_friction``, ``coulomb_friction``) enter linearly: with the joint coordinates s (nv,)
of the cut tree and the null space R = ds/dy of the loop closures (2), the equations of motion
(1) projected by R^T (the constraint forces drop out, R^T Phi_s^T = 0) are

    R^T T u = R^T tau(s, s', s''; theta0) + sum_j (theta_j - theta0_j) R^T d_j(s, s', s'')
              + sum_i c_i R^T e_i q_i' + sum_i F_i R^T e_i sign(q_i')                     (3)-(5)

with tau the inverse dynamics of the tree (MuJoCo's ``mj_inverse``, constraints off) at the
nominal parameters theta0, d_j = tau(theta0 + unit_j) - tau(theta0) its change per unit of the
inertial parameter j (exact: the dynamics are linear in masses and inertias), e_i the unit
vector of drive i's joint, c_i and F_i its viscous and Coulomb friction (MuJoCo's joint damping
and frictionloss). This is the joint-torque regressor of the base-parameter method (Gautier and
Khalil), here for a closed loop in independent coordinates. The arm lengths
(``arm_length_delta``) enter nonlinearly, through the kinematics: ``calibration`` estimates
them first, from the redundant drive encoders.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sliding_star.model.closure import LoopClosure
from sliding_star.scenarios import identified
from sliding_star.scenarios.schema import ScenarioError

#: Nominal value of each identifiable ``[plant]`` key (the nominal MJCF's own).
NOMINAL = {"payload": 0.0, "platform_mass_scale": 1.0, "arm_length_delta": 0.0, "carriage_mass_scale": 1.0,
           "arm_mass_scale": 1.0, "viscous_friction": 0.0, "coulomb_friction": 0.0}
#: Keys with one value per drive.
PER_DRIVE = ("arm_length_delta", "viscous_friction", "coulomb_friction")
#: Keys whose regressor column is a change of the model's masses and inertias.
INERTIAL = ("payload", "platform_mass_scale", "carriage_mass_scale", "arm_mass_scale")
#: The keys a robot's identification estimates unless told otherwise.
DEFAULT_PRISMATIC = ("payload", "carriage_mass_scale", "viscous_friction", "coulomb_friction", "arm_length_delta")
DEFAULT_ROTARY = ("payload", "arm_mass_scale", "viscous_friction", "coulomb_friction", "arm_length_delta")
#: A user's own MJCF file: its payload and drive friction (its platform mass scale is, at a
#: platform that barely turns, the payload again: ask for it with --parameters).
DEFAULT_FILE = ("payload", "viscous_friction", "coulomb_friction")
RobotLike = identified.RobotLike


@dataclass(frozen=True)
class Unknown:
    """One scalar unknown: a ``[plant]`` key, and the drive for a per-drive key.

    Attributes
    ----------
    key : str
    drive : int
        Drive index 0..nu-1 of a per-drive key, -1 for a scalar key.
    unit : str
    """

    key: str
    drive: int
    unit: str

    @property
    def label(self) -> str:
        """``payload`` or ``viscous_friction of drive2`` (drives counted from 1, as their joints)."""
        return self.key if self.drive < 0 else f"{self.key} of drive{self.drive + 1}"


def default_keys(robot: RobotLike) -> tuple[str, ...]:
    """The keys identified by default on robot ``robot`` (a name or a record)."""
    rec = identified.record(robot)
    if rec.source is not None:
        return tuple(k for k in DEFAULT_FILE if k in identified.allowed_keys(rec))
    return DEFAULT_ROTARY if rec.drive_kind == "rotary" else DEFAULT_PRISMATIC


def units(robot: RobotLike) -> dict[str, str]:
    """The unit of each identifiable key on robot ``robot`` (rotary drives: torques)."""
    rotary = identified.record(robot).drive_kind == "rotary"
    return {"payload": "kg", "platform_mass_scale": "", "carriage_mass_scale": "", "arm_mass_scale": "",
            "arm_length_delta": "m", "viscous_friction": "N m s/rad" if rotary else "N s/m",
            "coulomb_friction": "N m" if rotary else "N"}


def check_keys(robot: RobotLike, keys: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The keys to identify, checked against the robot's (``ScenarioError`` naming a wrong one)."""
    allowed = identified.allowed_keys(robot)
    for key in keys:
        if key not in allowed:
            raise ScenarioError(f"--parameters: {key!r} is not a parameter of robot "
                                f"{identified.record(robot).name!r}'s plant; "
                                f"known: {', '.join(allowed)}")
    if len(set(keys)) != len(keys) or not keys:
        raise ScenarioError(f"--parameters: expected distinct keys among {', '.join(allowed)}, got {list(keys)}")
    return tuple(keys)


def unknowns(robot: RobotLike, keys: tuple[str, ...]) -> list[Unknown]:
    """The scalar unknowns of the keys (a per-drive key gives one per drive), in key order."""
    nu, unit = identified.record(robot).drives, units(robot)
    return [Unknown(k, i, unit[k]) for k in keys for i in (range(nu) if k in PER_DRIVE else (-1,))]


def nominal_values(robot: RobotLike, keys: tuple[str, ...]) -> dict[str, Any]:
    """The nominal value of each key (per-drive keys as tuples)."""
    nu = identified.record(robot).drives
    return {k: (NOMINAL[k],) * nu if k in PER_DRIVE else NOMINAL[k] for k in keys}


def _named_dofs(model: mujoco.MjModel, names: tuple[str, ...]) -> np.ndarray:
    joints = [model.joint(n).id for n in names if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) >= 0]
    return np.array([model.jnt_dofadr[j] for j in joints], dtype=int)


class JointDynamics:
    """The projected equations (3)-(5) of one candidate structure, per sample.

    Parameters
    ----------
    robot : str or Robot
        A robot's name, or its record (a user's own file).
    values : dict
        The candidate's ``[plant]`` values (nominal inertial parameters and the calibrated arm
        lengths); the regressor columns are taken about them.
    inertial : tuple of str
        The inertial keys to give a column (each ``+1`` about ``values``).
    mjcf_path : Path, optional
        Sliding Star's MJCF.
    """

    def __init__(self, robot: RobotLike, values: dict[str, Any], inertial: tuple[str, ...] = (),
                 mjcf_path: Path | None = None) -> None:
        self.model, self.interface = identified.candidate(robot, values, mjcf_path)
        self.nv = self.model.nv
        self._data = mujoco.MjData(self.model)
        index = getattr(self.interface, "platform_index", None)  # the generic model's outputs, in order
        self.platform_dofs = np.asarray(index, dtype=int) if index is not None else \
            _named_dofs(self.model, ("platform_x", "platform_z", "platform_phi"))
        self.drive_dofs = np.array([self.model.jnt_dofadr[j] for j in self.model.actuator_trnid[:, 0]], dtype=int)
        self.transmission = np.zeros((self.nv, self.model.nu))  # T (nv, nu): gear on each drive's joint
        self.transmission[self.drive_dofs, np.arange(self.model.nu)] = self.model.actuator_gear[:, 0]
        self.other_dofs = np.setdiff1d(np.arange(self.nv), self.platform_dofs)
        self.closure_rows, ne = closure_rows(self.model)
        #: b (nu,) [1/s] of each drive's frictionloss: it opposes q' + q''/b, not q' alone (Coulomb column).
        self.friction_rate = friction_rate(self.model, self.drive_dofs)
        self.closure = LoopClosure(self.model, self.closure_rows, self.platform_dofs, self.drive_dofs, ne)
        variants = [values] + [{**values, k: values.get(k, NOMINAL[k]) + 1.0} for k in inertial]
        self._inverse = []
        for i, v in enumerate(variants):
            m = self.model if i == 0 else identified.candidate(robot, v, mjcf_path)[0]
            m = copy_without_constraints(m)
            self._inverse.append((m, mujoco.MjData(m)))

    def joint_state(self, q: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Joint coordinates s (nv,) of drive positions q (nu,): the least-squares closure of the
        loops (the forward kinematics), from ``guess`` (default qpos0: the home assembly mode)."""
        return self.closure.forward(np.asarray(q, dtype=float), guess).copy()

    def platform_state(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Joint coordinates s (nv,) of the platform position y (k,), loops closed from ``guess``."""
        return self.closure.closed(np.asarray(y, dtype=float), guess, None)[0].copy()

    def loop_residual(self, s: np.ndarray) -> np.ndarray:
        """The loop-closure residuals (m,) at s [m]: zero where the drives' readings agree."""
        return self.closure.position(s).efc_pos.take(self.closure_rows)

    def null_space(self, s: np.ndarray) -> np.ndarray:
        """R (nv, k) at s: Phi_s R = 0 with R's platform rows the identity, eq. (2)."""
        d = self._data
        d.qpos[:] = s
        mujoco.mj_fwdPosition(self.model, d)
        phi = np.asarray(d.efc_J).reshape(-1, self.nv)[: d.ne]
        r = np.zeros((self.nv, self.platform_dofs.size))
        r[self.platform_dofs] = np.eye(self.platform_dofs.size)
        r[self.other_dofs] = -np.linalg.pinv(phi[:, self.other_dofs]) @ phi[:, self.platform_dofs]
        return r

    def inverse(self, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray) -> np.ndarray:
        """tau (1 + n_inertial, nv): the tree's inverse dynamics at the candidate, then at each
        inertial variant (constraints, hence frictionloss, off) [N or N m]."""
        out = np.empty((len(self._inverse), self.nv))
        for i, (m, d) in enumerate(self._inverse):
            d.qpos[:], d.qvel[:], d.qacc[:] = s, sd, sdd
            mujoco.mj_inverse(m, d)
            out[i] = d.qfrc_inverse
        return out

    def rows(self, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray, u: np.ndarray,
             friction: tuple[bool, bool], sign: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One sample's equations (3)-(5) in the platform coordinates.

        Parameters
        ----------
        s, sd, sdd : ndarray, shape (nv,)
            Joint coordinates, velocities and accelerations.
        u : ndarray, shape (nu,)
            Drive inputs [N or N m].
        friction : (bool, bool)
            Whether to add the viscous and the Coulomb friction columns (nu each).
        sign : ndarray, shape (nu,), optional
            The Coulomb columns' sign of each drive (default sign(``slip``); the estimate gives
            it low-pass filtered as the forces are).

        Returns
        -------
        b : ndarray, shape (k,)
            R^T (T u - tau(theta0)): the part of the drive forces the candidate does not explain.
        w : ndarray, shape (k, n_columns)
            The regressor columns: inertial (in the order given), viscous, Coulomb.
        force : ndarray, shape (k,)
            R^T T u, the platform force of the drives [N, N m].
        """
        r = self.null_space(s)
        tau = self.inverse(s, sd, sdd)
        force = r.T @ (self.transmission @ u)
        b = force - r.T @ tau[0]
        cols = [r.T @ (t - tau[0]) for t in tau[1:]]
        rd = r[self.drive_dofs]  # rows of R for the drive joints: R^T e_i
        v = sd[self.drive_dofs]
        if friction[0]:
            cols.extend(rd[i] * v[i] for i in range(v.size))
        if friction[1]:
            sign = np.sign(self.slip(sd, sdd)) if sign is None else sign
            cols.extend(rd[i] * sign[i] for i in range(v.size))
        w = np.stack(cols, axis=1) if cols else np.zeros((r.shape[1], 0))
        return b, w, force

    def slip(self, sd: np.ndarray, sdd: np.ndarray) -> np.ndarray:
        """q' + q''/b (nu,) of each drive [m/s or rad/s]: what MuJoCo's frictionloss opposes (the
        soft constraint's reference acceleration is -b q'), the sign of its Coulomb force."""
        return sd[self.drive_dofs] + sdd[self.drive_dofs] / self.friction_rate

    def distribution(self, s: np.ndarray) -> np.ndarray:
        """pinv(R^T T) (nu, k): the minimum-norm drive inputs of a platform force, eq. (6)."""
        return np.linalg.pinv(self.null_space(s).T @ self.transmission)


def copy_without_constraints(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` whose constraints (the loop closures, frictionloss) are off: its
    ``mj_inverse`` is the inverse dynamics of the cut tree."""
    m = model.__copy__()
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return m


def closure_rows(model: mujoco.MjModel) -> tuple[np.ndarray, int]:
    """The equality rows of MuJoCo's constraint Jacobian that are not identically zero (a planar
    model's out-of-plane rows are: checked at qpos0 and three configurations about it), and the
    number of equality rows."""
    data, rng = mujoco.MjData(model), np.random.default_rng(0)
    peak = None
    for k in range(4):
        data.qpos[:] = model.qpos0 + (0.0 if k == 0 else rng.uniform(-0.3, 0.3, model.nq))
        mujoco.mj_fwdPosition(model, data)
        jac = np.abs(np.asarray(data.efc_J).reshape(-1, model.nv)[: data.ne]).max(axis=1)
        peak = jac if peak is None else np.maximum(peak, jac)
    return np.flatnonzero(peak > 1e-12), int(data.ne)


def friction_rate(model: mujoco.MjModel, dofs: np.ndarray) -> np.ndarray:
    """b = 2 / (d_max timeconst) [1/s] of the frictionloss of each dof in ``dofs``: MuJoCo's soft
    constraint drives the dof's acceleration to -b q' (its ``solreffriction`` (timeconst, damping
    ratio) and ``solimpfriction`` d_max; timeconst at least 2 dt)."""
    timeconst = np.maximum(model.dof_solref[dofs, 0], 2.0 * model.opt.timestep)
    return 2.0 / (model.dof_solimp[dofs, 1] * timeconst)
