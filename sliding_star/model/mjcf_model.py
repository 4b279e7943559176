"""The model in independent coordinates of any closed-loop MJCF, computed with MuJoCo's kinematics.

This is the paper's model of "Predictive Control of Redundant Parallel Robots and Trajectory
Planning", eqs. (1)-(6), for a mechanism given only as an MJCF file; Sliding Star's closed form
(``sliding_star.model.closed_form.RobotModel``) is its fast special case.

Naming contract (checked by ``GenericModel``, refused in one message):

- the loops are cut and closed by ``<connect>``, ``<weld>`` or ``<joint>`` equalities (every active
  equality closes a loop); every joint is a hinge or a slide (nq = nv, so s' = qvel);
- the platform coordinates y are the joints ``platform_x``, ``platform_y``, ``platform_z`` (slides,
  [m]) and ``platform_phi`` (hinge, [rad]) present, in this order or that of ``outputs`` (a site's
  coordinates get such joints on an output body: ``sliding_star.builders.user_mjcf``);
- the drives are the model's actuators, each with a joint transmission (``T`` has the gear in
  the row of that joint); u are the actuator controls (forces [N] or torques [N m]);
- the home configuration is ``qpos0``, or the ``home`` given (a user's keyframe ``home``): the
  loop closures start there (its assembly mode).

Physical coordinates s = qpos; the loop closures f(s) = 0 have MuJoCo's constraint Jacobian
Phi_s (the equality rows of ``efc_J``, rows identically zero in a planar model dropped once at
construction). With R = ds/dy, a null-space basis of Phi_s whose platform rows are the identity
(2), and s'' = R y'' + R' y', the equations of motion (1) multiplied by R^T give (3)-(5):

    y'' = f(y, y') + g(y) F,   f = (R^T M R)^-1 R^T (g0 - M R' y'),   g = (R^T M R)^-1,
    F = R^T g_r + R^T T u = F_g + F_tau                                              (4), (5)

with g_r the forces at rest (MuJoCo's qfrc_passive - qfrc_bias at s' = 0: gravity, and joint
springs if any) and g0 the velocity forces (the change of qfrc_passive - qfrc_bias with the
velocity: Coriolis and centrifugal forces, joint damping), so that f(y, 0) = 0 as in (5).
M is MuJoCo's joint-space inertia (with joint armature). The R' y' term is s'' at y'' = 0, from the time
derivative of Phi_s s' = 0: Phi_s (R' y') = -Phi_s' s'. For ``<connect>`` loops Phi_s' s' is the
difference of the two connected points' accelerations at s'' = 0, from MuJoCo's bias
accelerations (exact); with ``<weld>`` loops it is the directional derivative of MuJoCo's Phi_s
along s' by a fourth-order central difference (truncation ~1e-13 at the step used, rounding
~1e-13).

The configuration s of a platform position y (inverse kinematics, drive positions from y) and
the platform position of drive positions (forward kinematics) come from Newton's method on the
loop residuals (MuJoCo's ``efc_pos``) with the given coordinates held fixed, started from the
home configuration (``qpos0`` unless given) or a given guess: the assembly mode is the one nearest the guess.

Warm start: without a guess, or with one within ``WARM_RADIUS`` of a recent configuration (as a
controller passing the last evaluation's s), a platform position within ``WARM_RADIUS`` of one
of the last ``WARM_CONFIGURATIONS`` solved (from qpos0 or by this continuation) starts from that
configuration moved along R (Newton's method then needs one or two updates), falling back to
Newton from qpos0 (or the guess) if that does not converge quickly. Both stop at the
closure tolerance, so the results differ from a cold start by rounding (~1e-13), not by
history; the assembly mode is the one continued from home along the positions solved, which is
home's own wherever the workspace has no singularity between them.

The evaluations, the workspace check (``check_workspace``, ``conditioning``: the loops closed,
R and the drive Jacobian only) and the forward kinematics each close the loops with their own
MjData and warm starts (``sliding_star.model.closure``): a check of reference samples ahead
moves neither the configurations the evaluations start from nor MuJoCo's data they reuse.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np
from scipy.linalg import lapack

from sliding_star.errors import ModelError, NumericalError, WorkspaceError
from sliding_star.model.closure import (CLOSURE_TOLERANCE, JACOBIAN_STEP, MAX_NEWTON_ITERATIONS, MAX_WARM_ITERATIONS,
                                          STEP_TOLERANCE, WARM_RADIUS, Closure, LoopClosure)
from sliding_star.model.mjcf_compiled import compiled_model
from sliding_star.model.terms import ClosedPoint, ModelTerms, PointEvaluation, PointTransport, cross3, small_inverse

__all__ = ["CLOSURE_TOLERANCE", "JACOBIAN_STEP", "MAX_NEWTON_ITERATIONS", "MAX_WARM_ITERATIONS", "MIN_CONDITIONING",
           "OUTPUT_NAMES", "PLATFORM_JOINT_NAMES", "STEP_TOLERANCE", "WARM_CONFIGURATIONS", "WARM_RADIUS",
           "GenericModel"]

#: Names of the platform joints, in the order of the platform coordinates y.
PLATFORM_JOINT_NAMES = ("platform_x", "platform_y", "platform_z", "platform_phi")
#: Number of recent configurations kept for warm starts (a controller's measured y and the
#: reference samples it checks ahead lie apart).
WARM_CONFIGURATIONS = 4


#: Names of the platform coordinates y of each platform joint, and their units.
OUTPUT_NAMES = {"platform_x": ("x", "m"), "platform_y": ("y", "m"), "platform_z": ("z", "m"),
                "platform_phi": ("phi", "rad")}
#: Rows MuJoCo makes per loop-closure equality type.
EQUALITY_ROWS = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6, int(mujoco.mjtEq.mjEQ_JOINT): 1}
#: Smallest conditioning (1/cond of the drive Jacobian) of a usable platform position.
MIN_CONDITIONING = 0.02


def _where(what: str, y: np.ndarray) -> str:
    return f"{what} (" + ", ".join(f"{v:.4f}" for v in y) + ")"


def _conditioning(jac: np.ndarray) -> float:
    """1/cond of a drive Jacobian (nu, k): its smallest over its largest singular value
    (LAPACK's divide and conquer, values only)."""
    sv, info = lapack.dgesdd(jac, compute_uv=0)[1::2]
    if info != 0:
        raise NumericalError("drive Jacobian: no singular values")
    return float(sv[-1] / sv[0])


def _named_ids(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or f"#{i}" for i in range(count)]


class GenericModel:
    """Dynamics of a closed-loop mechanism in its platform coordinates y, from its MJCF: a
    ``sliding_star.model.protocol.Model`` (its methods take y; the ``*_at`` variants and
    ``terms_at`` take joint coordinates s).

    Parameters
    ----------
    model : mujoco.MjModel
        Compiled model following the naming contract of this module.
    source : str
        Name used in error messages.
    outputs : sequence of str, optional
        The platform coordinates y by name (``"x"``, ``"y"``, ``"z"``, ``"phi"``: the joints
        ``platform_<name>``), in the order of y; default every platform joint present.
    home : array_like, shape (nq,), optional
        The home configuration the loop closures start from (default ``qpos0``).

    Raises
    ------
    ModelError
        A model that breaks the naming contract (one message naming every problem).
    """

    def __init__(self, model: mujoco.MjModel, source: str = "MJCF", outputs: Sequence[str] | None = None,
                 home: np.ndarray | None = None) -> None:
        self.model = model
        self._source = source
        self._data = mujoco.MjData(model)
        self._check(model, source)
        self._ne = self._ne_expected()
        names = _named_ids(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        #: Names of the platform joints, in the order of y.
        self.platform_names = self._platform_joints(names, outputs, source)
        #: The home configuration (nq,): where the loop closures start (qpos0 unless given).
        self.home = self._home(home, source)
        self._outputs_given, self._home_given = None if outputs is None else tuple(outputs), home is not None
        #: Indices of the platform coordinates in qpos (= qvel).
        self.platform_index = np.array([model.jnt_qposadr[names.index(n)] for n in self.platform_names])
        others = np.ones(model.nv, dtype=bool)
        others[self.platform_index] = False
        self._other_index = np.flatnonzero(others)
        #: Joint names of the drives (actuated joints), in actuator order.
        self.drive_names = tuple(names[j] for j in model.actuator_trnid[:, 0])
        #: Indices of the drive coordinates in qpos.
        self.drive_index = np.array([model.jnt_qposadr[j] for j in model.actuator_trnid[:, 0]])
        #: T (nv, nu): generalised force of unit actuator controls (joint transmissions, gears).
        self.transmission = np.zeros((model.nv, model.nu))
        self.transmission[self.drive_index, np.arange(model.nu)] = model.actuator_gear[:, 0]
        self._rows = self._nonzero_rows()
        closure = (model, self._rows, self.platform_index, self.drive_index, self._ne, self.home)
        # One MjData each for the evaluations, the workspace check and the forward kinematics:
        # none moves the data or the warm starts of another.
        self._closure, self._check_closure, self._fk_closure = (LoopClosure(*closure) for _ in range(3))
        self._data = self._closure.data
        d = self._data
        self._qvel, self._qfrc_passive, self._qfrc_bias = d.qvel, d.qfrc_passive, d.qfrc_bias
        self._cacc, self._cvel, self._site_xpos, self._subtree_com = d.cacc, d.cvel, d.site_xpos, d.subtree_com
        #: Number of independent loop-closure equations (rows of Phi_s).
        self.n_constraints = int(self._rows.size)
        #: Model name (MuJoCo's ``<mujoco model=...>``).
        self.name = str(model.names[: model.names.index(b"\0")].decode() if model.names else source)
        #: Number k of platform coordinates (outputs) and nu of drives.
        self.n_outputs = int(self.platform_index.size)
        self.n_drives = int(model.nu)
        #: Names and units of the platform coordinates y, in order ("x", "z", "phi"; m, rad).
        self.output_names = tuple(OUTPUT_NAMES[n][0] for n in self.platform_names)
        self.output_units = tuple(OUTPUT_NAMES[n][1] for n in self.platform_names)
        hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
        drive_joints = model.actuator_trnid[:, 0]
        #: Unit of each drive input: "N" (slide) or "N m" (hinge).
        self.drive_units = tuple("N m" if int(model.jnt_type[j]) == hinge else "N" for j in drive_joints)
        #: Largest drive input magnitude (nu,) [N or N m] (actuator ctrlrange; inf if unlimited).
        self.force_limit = np.array([max(abs(lo), abs(hi)) if model.actuator_ctrllimited[a] else np.inf
                                     for a, (lo, hi) in enumerate(model.actuator_ctrlrange)], dtype=float)
        #: The compiled closed form (none for a generic model; see ``RobotModel``).
        self.kernel = None
        self._drive_range = [(float(model.jnt_range[j, 0]), float(model.jnt_range[j, 1])) if model.jnt_limited[j]
                             else None for j in drive_joints]  # [m or rad], None if unlimited
        self._points = self._connect_points()
        self._point_roots = None if self._points is None else model.body_rootid[self._points[0]]
        self._transport = None if self._points is None else PointTransport(self._points[0], model.nbody, self._rows)
        self._site_points = self._points is not None and bool(np.all(self._points[1] >= 0))
        self._here: ClosedPoint | None = None  # the terms whose configuration MuJoCo's data holds
        damping = ("dof_damping", "dof_dampingpoly", "actuator_damping", "actuator_dampingpoly", "tendon_damping",
                   "tendon_dampingpoly", "flex_damping", "flex_edgedamping")
        #: Whether MuJoCo's passive forces change with the velocity (damping, fluid): if not, the
        #: velocity pass needs MuJoCo's com velocities and bias forces only.
        self._velocity_passive = bool(any(np.any(getattr(model, f, 0.0)) for f in damping)
                                      or model.opt.viscosity or model.opt.density)
        #: The compiled evaluate, acceleration and forward kinematics (``mjcf_compiled``); None: the reference.
        self._compiled = None
        self._compiled = compiled_model(model, self._rows, self.platform_index, self.drive_index, self._ne,
                                        self._points, self._velocity_passive, WARM_CONFIGURATIONS, self.home)

    @property
    def drive_ranges(self) -> list[tuple[float, float] | None]:
        return list(self._drive_range)  # each drive joint's (lo, hi) [m or rad], None where unlimited

    @property
    def compiled(self) -> object | None:
        """The compiled generic model (``sliding_star.model._mjcf_kernels.Model``: ``evaluate``,
        ``acceleration`` and the forward kinematics in C, the object the compiled generic GPC
        step takes), or None where the reference runs."""
        return self._compiled

    def use_reference(self) -> None:
        """Run the Python reference from now on, not the compiled evaluations (the same numbers
        to rounding): what a transcription of it (the exported C) reproduces bit for bit."""
        self._compiled = None

    @classmethod
    def from_mjcf(cls, path: str | Path) -> "GenericModel":
        """The generic model of an MJCF file."""
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"{path}: MJCF file not found")
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except Exception as exc:  # MuJoCo raises ValueError with a multi-line message
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ModelError(f"{path}: cannot load MJCF: {first}") from None
        return cls(model, str(path))

    @staticmethod
    def _platform_joints(names: list[str], outputs: Sequence[str] | None, source: str) -> tuple[str, ...]:
        """The platform joints of y: those ``outputs`` names (x, y, z, phi), else every one present."""
        if outputs is None:
            return tuple(n for n in PLATFORM_JOINT_NAMES if n in names)
        joints = tuple(f"platform_{n}" for n in outputs)
        missing = [j for j in joints if j not in names]
        if missing or len(set(joints)) != len(joints) or not joints:
            raise ModelError(f"{source}: outputs {list(outputs)}: need distinct platform joints, "
                             f"missing {', '.join(missing) or 'none'}")
        return joints

    def _home(self, home: np.ndarray | None, source: str) -> np.ndarray:
        home = np.array(self.model.qpos0 if home is None else home, dtype=float)
        if home.shape != (self.model.nq,) or not np.all(np.isfinite(home)):
            raise ModelError(f"{source}: home must be {self.model.nq} finite joint coordinates, got shape {home.shape}")
        return home

    @staticmethod
    def _check(model: mujoco.MjModel, source: str) -> None:
        """Refuse a model outside the naming contract, naming every problem in one message."""
        problems = []
        names = _named_ids(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        simple = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))
        bad = [n for n, t in zip(names, model.jnt_type) if int(t) not in simple]
        if bad:
            problems.append("only hinge and slide joints are allowed, not " + ", ".join(bad))
        kinds = {"platform_x": mujoco.mjtJoint.mjJNT_SLIDE, "platform_y": mujoco.mjtJoint.mjJNT_SLIDE,
                 "platform_z": mujoco.mjtJoint.mjJNT_SLIDE, "platform_phi": mujoco.mjtJoint.mjJNT_HINGE}
        present = [n for n in PLATFORM_JOINT_NAMES if n in names]
        if not present:
            problems.append("no platform joint (" + ", ".join(PLATFORM_JOINT_NAMES) + ")")
        for n in present:
            if int(model.jnt_type[names.index(n)]) != int(kinds[n]):
                problems.append(f"joint '{n}' must be a {'hinge' if n == 'platform_phi' else 'slide'}")
        if model.nu == 0:
            problems.append("no actuator (drive)")
        for a, name in enumerate(_named_ids(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu)):
            if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
                problems.append(f"actuator '{name}' must act on a joint")
        if model.neq == 0 or any(int(t) not in EQUALITY_ROWS for t, on in zip(model.eq_type, model.eq_active0) if on):
            problems.append("the loops must be closed by connect, weld or joint equalities (and only those)")
        if problems:
            raise ModelError(f"{source}: not a closed-loop model: " + "; ".join(problems))

    # --------------------------------------------------------------------------- MuJoCo calls
    def __reduce__(self):
        """Pickle as the compiled model and its source name (MuJoCo pickles an MjModel); the
        working data and the last configuration are made anew."""
        return (self.__class__, (self.model, self._source, self._outputs_given,
                                 self.home if self._home_given else None))

    def _position(self, s: np.ndarray) -> mujoco.MjData:
        """The evaluations' MjData after MuJoCo's position stage at configuration s (kinematics
        and constraints; ``_point_here`` adds the mass matrix)."""
        self._here = None
        return self._closure.position(s)

    def _ne_expected(self) -> int:
        return int(sum(EQUALITY_ROWS[int(t)] for t, on in zip(self.model.eq_type, self.model.eq_active0) if on))

    def _raw_jacobian(self, d: mujoco.MjData) -> np.ndarray:
        return np.asarray(d.efc_J).reshape(-1, self.model.nv)[: d.ne]

    def _nonzero_rows(self) -> np.ndarray:
        """Equality rows of efc_J that are not identically zero (checked at 4 configurations)."""
        rng, d = np.random.default_rng(0), self._data
        peak = np.zeros(self._ne_expected())
        for k in range(4):
            d.qpos[:] = self.home + (0.0 if k == 0 else rng.uniform(-0.3, 0.3, self.model.nq))
            mujoco.mj_fwdPosition(self.model, d)
            peak = np.maximum(peak, np.abs(self._raw_jacobian(d)).max(axis=1))
        return np.flatnonzero(peak > 1e-12)

    def _connect_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The connected points of the active loops, two per ``<connect>`` in equality order:
        their bodies (2c,), sites (2c,, -1 for a body anchor) and body-frame anchors (2c, 3);
        None when a weld closes a loop (then Phi_s' s' is taken by differences)."""
        m = self.model
        bodies, sites, anchors = [], [], []
        for e in range(m.neq):
            if not m.eq_active0[e]:
                continue
            if int(m.eq_type[e]) != int(mujoco.mjtEq.mjEQ_CONNECT):
                return None
            for obj, part in ((m.eq_obj1id[e], slice(0, 3)), (m.eq_obj2id[e], slice(3, 6))):
                if int(m.eq_objtype[e]) == int(mujoco.mjtObj.mjOBJ_SITE):
                    bodies.append(m.site_bodyid[obj])
                    sites.append(obj)
                    anchors.append(m.site_pos[obj])
                else:
                    bodies.append(obj)
                    sites.append(-1)
                    anchors.append(m.eq_data[e, part])
        return np.array(bodies), np.array(sites), np.array(anchors, dtype=float)

    def _point_positions(self, d: mujoco.MjData) -> np.ndarray:
        """World positions (2c, 3) of the connected points at the current kinematics."""
        bodies, sites, anchors = self._points
        if self._site_points:
            return self._site_xpos.take(sites, 0)
        xmat = d.xmat[bodies].reshape(-1, 3, 3)
        return d.xpos[bodies] + np.einsum("pij,pj->pi", xmat, anchors)

    def constraint_jacobian(self, y: np.ndarray) -> np.ndarray:
        """Phi_s (m, nv) at the platform position y (k,), loops closed: ``constraint_jacobian_at``
        of its joint coordinates, eq. (1)."""
        return self.constraint_jacobian_at(self._point(y, None).s)

    def constraint_jacobian_at(self, s: np.ndarray) -> np.ndarray:
        """Phi_s (m, nv): MuJoCo's loop-closure Jacobian at the joint coordinates s (nv,) without
        its identically zero rows, eq. (1)."""
        return self._raw_jacobian(self._position(np.asarray(s, dtype=float)))[self._rows].copy()

    def loop_residual(self, s: np.ndarray) -> np.ndarray:
        """Loop-closure residuals f(s) (m,) [m, rad] (MuJoCo's efc_pos of the kept rows)."""
        d = self._position(np.asarray(s, dtype=float))
        return np.asarray(d.efc_pos[: d.ne])[self._rows].copy()

    def degrees_of_freedom(self, s: np.ndarray | None = None) -> int:
        """nv - rank Phi_s at s (default: the home configuration)."""
        s = self.home if s is None else s
        return int(self.model.nv - np.linalg.matrix_rank(self.constraint_jacobian_at(s), tol=1e-9))

    # ----------------------------------------------------------------------------- kinematics
    def joint_coordinates(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """All joint coordinates s (nv,) of the platform position y (k,) [m, rad], loops closed.

        Parameters
        ----------
        y : array_like, shape (k,)
            Platform coordinates.
        guess : array_like, shape (nv,), optional
            Start of Newton's method (default: the home configuration, or the last
            configuration near y): picks the assembly mode.
        """
        return self._point(y, guess).s.copy()

    def inverse_kinematics(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Drive positions q (nu,) [m or rad] of the platform position y (k,)."""
        return self._point(y, guess).s[self.drive_index]

    def forward_kinematics(self, q: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Platform position y (k,) of the drive positions q (nu,), loops closed from ``guess``
        (default home)."""
        return self.forward_configuration(q, guess)[self.platform_index]

    def forward_configuration(self, q: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Joint coordinates s (nv,) of the drive positions q (nu,), loops closed from ``guess``.

        More drives than platform coordinates over-determine the loops: drive positions that do
        not quite agree (a soft or perturbed plant) give the least-squares fit of the loop
        residuals, by Gauss-Newton until the step is below ``STEP_TOLERANCE``. With a guess near
        the last solution it starts from the last solution moved to q along ds/dq (a warm start:
        the same solution to the tolerance, fewer iterations).

        Raises
        ------
        NumericalError
            Drive positions that are not nu finite numbers; no convergence.
        WorkspaceError
            No configuration fits the drive positions within ``FK_MISS_LIMIT``.
        """
        if self._compiled is not None and (s := self._compiled.forward(q, guess)) is not None:
            return s
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n_drives,) or not math.isfinite(float(q.sum())):
            raise NumericalError(f"forward kinematics needs {self.n_drives} finite drive positions, got {q!r}")
        return self._fk_closure.forward(q, guess)

    def drive_jacobian(self, y: np.ndarray) -> np.ndarray:
        """J (nu, k) at the platform position y, with R^T T = J^T (dq/dy times each drive's gear)."""
        return self._point(y, None).drive_map.T.copy()

    def _checked(self, y: np.ndarray) -> Closure:
        """The loops closed at y for the workspace check: its own data and warm starts (the
        evaluations' stay where they are), R and J only (no mass matrix, no velocity pass)."""
        c = self._check_closure
        near, distance = c.near(y, None)
        if near is not None and distance == 0.0:
            return near
        s, continues = c.closed(y, None, near)
        inverse = None if c.square else c.inverse_other()
        r = c.null_space(inverse)
        point = Closure(y=y.copy(), s=s, r=r, inverse=inverse, jac=c.drive_jacobian(r))
        if continues:
            c.remember(point, near, WARM_CONFIGURATIONS)
        return point

    def conditioning(self, y: np.ndarray) -> float:
        """Singularity measure in [0, 1]: 1/cond of the drive Jacobian at y."""
        return _conditioning(self._checked(np.asarray(y, dtype=float)).jac)

    def check_workspace(self, y: np.ndarray, what: str = "target") -> None:
        """Raise ``WorkspaceError`` unless the loops close at y (k,), the drive joints stay in
        their ranges and the drive Jacobian is well conditioned (>= ``MIN_CONDITIONING``)."""
        y = np.asarray(y, dtype=float)
        if y.shape != (self.n_outputs,) or not math.isfinite(float(y.sum())):
            raise WorkspaceError(f"{what} must be a finite platform position ({', '.join(self.output_names)}), "
                                 f"got {y!r}")
        try:
            point = self._checked(y)
            c = _conditioning(point.jac)
        except NumericalError:
            raise WorkspaceError(f"{_where(what, y)} is outside the workspace: the loops do not close there") from None
        for i, (v, limits) in enumerate(zip(point.s[self.drive_index].tolist(), self._drive_range)):
            if limits is not None and not limits[0] <= v <= limits[1]:
                lo, hi = limits
                raise WorkspaceError(f"{_where(what, y)} is outside the workspace: drive{i + 1} would be at "
                                     f"{v:.4f}, beyond its range [{lo:.4f}, {hi:.4f}]")
        if c < MIN_CONDITIONING:
            raise WorkspaceError(f"{_where(what, y)} is outside the workspace: too close to a singularity "
                                 f"(conditioning {c:.3g} < {MIN_CONDITIONING})")

    def null_space(self, y: np.ndarray) -> np.ndarray:
        """R = ds/dy (nv, k) at the platform position y (k,), loops closed: null-space basis of
        Phi_s with identity platform rows, eq. (2)."""
        return self._point(y, None).r.copy()

    def null_space_at(self, s: np.ndarray) -> np.ndarray:
        """R = ds/dy (nv, k) at the joint coordinates s (nv,) (a configuration with the loops
        closed, such as a plant's logged qpos), eq. (2)."""
        self._position(np.asarray(s, dtype=float))
        c = self._closure
        return c.null_space(None if c.square else c.inverse_other())

    def phi_dot_sd(self, s: np.ndarray, sd: np.ndarray) -> np.ndarray:
        """Phi_s' s' (m,) at a configuration s (nv,) and velocity s' (nv,): for ``<connect>``
        loops the difference of the connected points' accelerations at s'' = 0 (MuJoCo's
        bias accelerations, exact); by differences (``phi_dot_sd_difference``) with welds."""
        s = np.array(s, dtype=float)
        self._position(s)
        sd = np.atleast_2d(np.asarray(sd, dtype=float))
        return self._velocity_pass(self._point_here(s, None), sd, with_phi_dot=True)[1][0]

    def phi_dot_sd_difference(self, s: np.ndarray, sd: np.ndarray) -> np.ndarray:
        """Phi_s' s' (m,): the derivative of Phi_s along s', by a fourth-order central difference
        (truncation ~1e-13 at the step used, rounding ~1e-13)."""
        s, sd = np.asarray(s, dtype=float), np.asarray(sd, dtype=float)
        scale = float(np.abs(sd).max())
        if scale == 0.0:
            return np.zeros(self._rows.size)
        h = JACOBIAN_STEP / scale
        jac = {k: self.constraint_jacobian_at(s + k * h * sd) for k in (-2, -1, 1, 2)}
        dphi = (8.0 * (jac[1] - jac[-1]) - (jac[2] - jac[-2])) / (12.0 * h)
        return dphi @ sd

    # -------------------------------------------------------------------------------- dynamics
    def _point(self, y: np.ndarray, guess: np.ndarray | None) -> ClosedPoint:
        """The velocity-free terms at the platform position y (k,), loops closed (warm start)."""
        y = np.array(y, dtype=float)
        c = self._closure
        near, distance = c.near(y, guess)
        if near is not None and distance == 0.0:
            if self._here is not near:
                self._position(near.s)  # MuJoCo's data back at its configuration
                c.mass_stage()
                self._here = near
            return near
        s, continues = c.closed(y, guess, near)
        point = self._point_here(s, y)
        if continues:  # it takes the place of the configuration it continued, at the front
            c.remember(point, near, WARM_CONFIGURATIONS)
        return point

    def _point_here(self, s: np.ndarray, y: np.ndarray | None) -> ClosedPoint:
        """The velocity-free terms at the closed configuration s where MuJoCo's data stands:
        R (2), M, the rest forces g_r, R^T M R (3), F_g (4) and R^T T (4)."""
        m, d, c = self.model, self._data, self._closure
        inverse = c.inverse_other()  # of Phi_s's columns of the other coordinates
        r = c.null_space(inverse)  # s_o' = -Phi_o^-1 Phi_y y', eq. (2)
        c.mass_stage()
        full_m = np.empty((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full_m)
        self._qvel.fill(0.0)
        mujoco.mj_fwdVelocity(m, d)  # at rest: gravity (and springs, if any)
        g_r = self._qfrc_passive - self._qfrc_bias
        rest_bias = None if self._velocity_passive else self._qfrc_bias.copy()
        transport = None
        if self._transport is not None:  # the connected points from their bodies' subtree com
            transport = self._transport.transport(self._point_positions(d) - self._subtree_com.take(self._point_roots, 0))
        rt = r.T
        mr = full_m @ r
        rdot_map = inverse.T @ mr[self._other_index]  # Phi_s' s' -> -R^T M R' y' (R' y' = -Phi_o^-1 Phi_s' s' on "other")
        point = ClosedPoint(y=s[self.platform_index] if y is None else y, s=s, inverse=inverse, r=r,
                            full_m=full_m, g_r=g_r, rest_bias=rest_bias, transport=transport, rdot_map=rdot_map,
                            reduced_mass=rt @ mr,                                  # eq. (3)
                            gravity_force=rt @ g_r,                                # F_g, eq. (4)
                            drive_map=c.drive_jacobian(r).T)                       # R^T T, eq. (4)
        self._here = point
        return point

    def _velocity_pass(self, p: ClosedPoint, sd: np.ndarray,
                       with_phi_dot: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """h = R^T (g0 - M R' y') (n, k) of (5) at the point p for n joint velocities sd (n, nv),
        and if asked Phi_s' s' (n, m) (MuJoCo's data at p.s: left at the last velocity).

        g0 is the change of qfrc_passive - qfrc_bias from rest; R' y' = s'' at y'' = 0 solves
        Phi_s s'' = -Phi_s' s' with zero platform rows, where for connected points Phi_s' s' is
        the difference of their accelerations at s'' = 0: a = a_o + alpha x r + w x (v_o + w x r)
        from MuJoCo's com-based bias accelerations (cacc at qacc = 0, its uniform -gravity
        cancels in the difference) and velocities (cvel) of their bodies (``PointTransport``).
        """
        m, d = self.model, self._data
        n = sd.shape[0]
        forces = np.empty((n, m.nv))
        motion = np.empty((n, 2, m.nbody, 6))  # cacc, cvel: (angular, linear) of every body
        analytic = p.transport is not None
        d.qacc[:] = 0.0
        qvel, passive, bias, cacc, cvel = self._qvel, self._qfrc_passive, self._qfrc_bias, self._cacc, self._cvel
        fwd_velocity, com_velocity, rne, rne_post = mujoco.mj_fwdVelocity, mujoco.mj_comVel, mujoco.mj_rne, \
            mujoco.mj_rnePostConstraint
        general = self._velocity_passive
        for j in range(n):
            qvel[:] = sd[j]
            if general:
                fwd_velocity(m, d)
                np.subtract(passive, bias, out=forces[j])
            else:  # the bias forces alone (as MuJoCo's velocity stage computes them)
                com_velocity(m, d)
                rne(m, d, 0, forces[j])
            if analytic:
                rne_post(m, d)
                motion[j, 0] = cacc
                motion[j, 1] = cvel
        h = ((forces - p.g_r) if general else (p.rest_bias - forces)) @ p.r
        phi_dot = None
        if analytic:
            width = 3 * self._transport.n_points
            at = (motion.reshape(2 * n, -1) @ p.transport).reshape(n, 2, 2 * width)
            turn = cross3(at[:, 1, width:].reshape(n, -1, 3), at[:, 1, :width].reshape(n, -1, 3))  # w x v
            a = at[:, 0, :width] + turn.reshape(n, width)  # the points' accelerations at s'' = 0
            phi_dot = a @ self._transport.difference       # Phi_s' s' (their uniform -gravity cancels here)
            h += phi_dot @ p.rdot_map                      # - R^T M R' y', eq. (5)
        else:
            phi_dot = np.array([self.phi_dot_sd_difference(p.s, v) for v in sd])
            self._position(p.s)
            h += phi_dot @ p.rdot_map
        return h, phi_dot

    def terms(self, y: np.ndarray, yd: np.ndarray, guess: np.ndarray | None = None) -> ModelTerms:
        """The terms of the reduced model at the platform state (y, y').

        Parameters
        ----------
        y, yd : array_like, shape (k,)
            Platform coordinates [m, rad] and velocities [m/s, rad/s].
        guess : array_like, shape (nv,), optional
            Start of the loop closure (default: home, or the last configuration near y).
        """
        p = self._point(y, guess)
        return self._terms_of(p, p.r @ np.asarray(yd, dtype=float))

    def terms_at(self, s: np.ndarray, sd: np.ndarray) -> ModelTerms:
        """The terms of the reduced model at a closed-loop configuration s (nv,) and velocity s' (nv,)."""
        s = np.array(s, dtype=float)
        self._position(s)
        return self._terms_of(self._point_here(s, None), np.asarray(sd, dtype=float))

    def _terms_of(self, p: ClosedPoint, sd: np.ndarray) -> ModelTerms:
        if np.any(sd):
            h, phi_dot = self._velocity_pass(p, sd[None, :], with_phi_dot=True)
            h, x = h[0], np.zeros(self.model.nv)
            x[self._other_index] = -(p.inverse @ phi_dot[0])  # R' y' = s'' at y'' = 0
        else:
            h, x = np.zeros(self.n_outputs), np.zeros(self.model.nv)
        return ModelTerms(s=p.s.copy(), sd=sd, r=p.r.copy(), rdot_yd=x, reduced_mass=p.reduced_mass.copy(),
                          h=h, gravity_force=p.gravity_force.copy(), drive_map=p.drive_map.copy())

    def dynamics(self, y: np.ndarray, yd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reduced model (5): y'' = f(y, y') + g(y) F.

        Parameters
        ----------
        y, yd : array_like, shape (k,)
            Platform coordinates [m, rad] and velocities [m/s, rad/s].

        Returns
        -------
        f : ndarray, shape (k,)
            (R^T M R)^-1 R^T (g0 - M R' y'); zero when y' = 0.
        g : ndarray, shape (k, k)
            (R^T M R)^-1.
        """
        e = self.evaluate(y, np.asarray(yd, dtype=float)[None, :])
        return e.f[0], e.g

    def evaluate(self, y: np.ndarray, velocities: np.ndarray, guess: np.ndarray | None = None) -> PointEvaluation:
        """The reduced model at y (k,) for m velocities (m, k) in one pass (``PointEvaluation``).

        One loop closure (warm-started from the last configuration near y), the velocity-free
        terms once, and per velocity one MuJoCo velocity stage; f is exactly zero at y' = 0
        (with every velocity at rest g is inverted only when asked for).
        """
        if self._compiled is not None and (e := self._compiled.evaluate(y, velocities, guess)) is not None:
            return e.attach(y, velocities, self.evaluate, self.acceleration)
        vel = np.asarray(velocities, dtype=float)
        if vel.ndim != 2:
            vel = np.atleast_2d(vel)
        p = self._point(y, guess)
        moving = [any(v) for v in vel.tolist()]
        g = small_inverse(p.reduced_mass, "reduced mass matrix") if any(moving) else None
        if all(moving):
            f = self._velocity_pass(p, vel @ p.r.T)[0] @ g.T
        else:
            f = np.zeros((vel.shape[0], self.n_outputs))
            if g is not None:
                f[moving] = self._velocity_pass(p, vel[moving] @ p.r.T)[0] @ g.T
        return PointEvaluation(p.s.copy(), p.reduced_mass.copy(), g, p.drive_map.T.copy(), p.gravity_force.copy(), f,
                               np.array(y, dtype=float), vel.copy(), self.evaluate, self.acceleration)

    def at(self, y: Sequence[float], velocities: Sequence | None = None,
           near: PointEvaluation | None = None) -> PointEvaluation:
        """The model at the platform position y (k,) (``ModelPoint``): ``evaluate`` at the
        velocities (m, k) (default: y' = 0), the loop closure started from the point ``near``
        (a point of this model nearby: its assembly mode) if given."""
        vel = np.zeros((1, self.n_outputs)) if velocities is None else velocities
        return self.evaluate(y, vel, None if near is None else near.s)

    def reduced_mass(self, y: np.ndarray) -> np.ndarray:
        """R^T M R (k, k) at y, eq. (3)."""
        return self._point(y, None).reduced_mass.copy()

    def gravity_force(self, y: np.ndarray) -> np.ndarray:
        """F_g = R^T g_r (k,) [N, N m] at the platform position y, eq. (4)."""
        return self._point(y, None).gravity_force.copy()

    def acceleration(self, y: np.ndarray, yd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Platform acceleration y'' (k,) under drive inputs u (nu,), eqs. (4)-(5)."""
        if self._compiled is not None and (a := self._compiled.acceleration(y, yd, u)) is not None:
            return a
        return self.acceleration_of(self.terms(y, yd), u)

    @staticmethod
    def acceleration_of(t: ModelTerms, u: np.ndarray) -> np.ndarray:
        """Platform acceleration y'' (k,) from precomputed terms and drive inputs u (nu,), eq. (5)."""
        force = t.gravity_force + t.drive_map @ np.asarray(u, dtype=float)  # F, eq. (4)
        return np.linalg.solve(t.reduced_mass, t.h + force)

    def distribute(self, y: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Minimum-norm drive inputs u (nu,) [N or N m] producing the resultant F (k,), eq. (6).

        ``u = T^T R (R^T T T^T R)^-1 (F - F_g)``; ``distribute(y, 0)`` is the gravity compensation.

        Parameters
        ----------
        y : array_like, shape (k,)
            Platform coordinates [m, rad].
        force : array_like, shape (k,)
            Resultant F of (4) on the platform coordinates [N, N m].
        """
        return self.distribute_with(self._point(y, None), force)

    @staticmethod
    def distribute_with(t: ModelTerms | ClosedPoint, force: np.ndarray) -> np.ndarray:
        """Eq. (6) from precomputed terms: u (nu,) for the resultant F (k,)."""
        b = t.drive_map
        return b.T @ np.linalg.solve(b @ b.T, np.asarray(force, dtype=float) - t.gravity_force)

    def internal_force(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The internal (antagonistic) part (nu,) of drive inputs u at y: its projection on the
        null space of R^T T; it moves nothing."""
        b = self._point(y, None).drive_map
        u = np.asarray(u, dtype=float)
        return u - np.linalg.pinv(b) @ (b @ u)
