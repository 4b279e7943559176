"""The model in independent coordinates of any closed-loop MJCF, computed with MuJoCo's kinematics.

This is the paper's model of "Predictive Control of Redundant Parallel Robots and Trajectory
Planning", eqs. (1)-(6), for a mechanism given only as an MJCF file; Sliding Star's closed form
(``sliding_star.model.RobotModel``) is its fast special case.

Naming contract (checked by ``GenericModel``, refused in one message):

- the loops are cut and closed by ``<connect>`` or ``<weld>`` equalities (all equalities of the
  model are loop closures); every joint is a hinge or a slide (nq = nv, so s' = qvel);
- the platform coordinates y are the joints named ``platform_x``, ``platform_z`` (slides, [m])
  and ``platform_phi`` (hinge, [rad]), those present, in this order;
- the drives are the model's actuators, each with a joint transmission (``T`` has the gear in
  the row of that joint); u are the actuator controls (forces [N] or torques [N m]).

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
derivative of Phi_s s' = 0: Phi_s (R' y') = -Phi_s' s', with Phi_s' s' the directional
derivative of Phi_s along s' taken by a fourth-order central difference of MuJoCo's Phi_s
(truncation ~1e-13 at the step used, rounding ~1e-13).

The configuration s of a platform position y (inverse kinematics, drive positions from y) and
the platform position of drive positions (forward kinematics) come from Newton's method on the
loop residuals (MuJoCo's ``efc_pos``) with the given coordinates held fixed, started from the
home configuration ``qpos0`` or a given guess: the assembly mode is the one nearest the guess.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sliding_star.errors import ModelError, NumericalError, WorkspaceError

#: Names of the platform joints, in the order of the platform coordinates y.
PLATFORM_JOINT_NAMES = ("platform_x", "platform_z", "platform_phi")
#: Loop residual below which Newton's method stops [m or rad].
CLOSURE_TOLERANCE = 1e-13
#: Largest number of Newton iterations for a configuration.
MAX_NEWTON_ITERATIONS = 50
#: Largest gain of a solve with the loop-closure Jacobian before the configuration counts as singular.
SINGULAR_GAIN = 1e8
#: Step of the central difference of Phi_s along s', in coordinate units [m or rad].
JACOBIAN_STEP = 1e-3


#: Names of the platform coordinates y of each platform joint, and their units.
OUTPUT_NAMES = {"platform_x": ("x", "m"), "platform_z": ("z", "m"), "platform_phi": ("phi", "rad")}
#: Smallest conditioning (1/cond of the drive Jacobian) of a usable platform position.
MIN_CONDITIONING = 0.02


@dataclass(frozen=True)
class PointEvaluation:
    """The reduced model at one platform position y for several velocities, in one pass.

    What a controller needs every step: (5) and its difference linearization (7)-(8) evaluate
    f at a few velocities and g, R^T T, F_g once at the same y.

    Attributes
    ----------
    s : ndarray, shape (nv,)
        Joint coordinates of y, loops closed [m, rad].
    reduced_mass : ndarray, shape (k, k)
        R^T M R, eq. (3).
    g : ndarray, shape (k, k)
        g(y) = (R^T M R)^-1, eq. (5).
    drive_jacobian : ndarray, shape (nu, k)
        J with R^T T = J^T, eq. (4) (dq/dy times the gear).
    gravity_force : ndarray, shape (k,)
        F_g = R^T g_r, eq. (4) [N, N m].
    f : ndarray, shape (m, k)
        f(y, y'_j) of (5) for each of the m velocities given.
    """

    s: np.ndarray
    reduced_mass: np.ndarray
    g: np.ndarray
    drive_jacobian: np.ndarray
    gravity_force: np.ndarray
    f: np.ndarray


@dataclass(frozen=True)
class ModelTerms:
    """The terms of the reduced model (3)-(5) at one state (k platform coordinates, nu drives).

    Attributes
    ----------
    s, sd : ndarray, shape (nv,)
        Joint coordinates (qpos) [m, rad] and velocities s' = R y' [m/s, rad/s].
    r : ndarray, shape (nv, k)
        R = ds/dy, eq. (2).
    rdot_yd : ndarray, shape (nv,)
        R' y' = s'' at y'' = 0.
    reduced_mass : ndarray, shape (k, k)
        R^T M R, eq. (3) [kg, kg m, kg m^2].
    h : ndarray, shape (k,)
        R^T (g0 - M R' y') [N, N m].
    gravity_force : ndarray, shape (k,)
        F_g = R^T g_r, eq. (4) [N, N m].
    drive_map : ndarray, shape (k, nu)
        R^T T: platform force of unit drive inputs.
    """

    s: np.ndarray
    sd: np.ndarray
    r: np.ndarray
    rdot_yd: np.ndarray
    reduced_mass: np.ndarray
    h: np.ndarray
    gravity_force: np.ndarray
    drive_map: np.ndarray


def _solve(a: np.ndarray, b: np.ndarray, what: str) -> np.ndarray:
    """a^-1 b for square a (least squares otherwise); a singular or ill-conditioned a is reported."""
    if a.shape[0] == a.shape[1]:
        try:
            x = np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            raise NumericalError(f"{what}: singular configuration") from None
    else:
        x, _, rank, _ = np.linalg.lstsq(a, b, rcond=None)
        if rank < a.shape[1]:
            raise NumericalError(f"{what}: singular configuration")
    if not np.all(np.isfinite(x)) or np.abs(x).max() > SINGULAR_GAIN:
        raise NumericalError(f"{what}: singular configuration (gain {np.abs(x).max():.3g})")
    return x


def _named_ids(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or f"#{i}" for i in range(count)]


class GenericModel:
    """Dynamics of a closed-loop mechanism in its platform coordinates y, from its MJCF.

    Parameters
    ----------
    model : mujoco.MjModel
        Compiled model following the naming contract of this module.
    source : str
        Name used in error messages.

    Raises
    ------
    ModelError
        A model that breaks the naming contract (one message naming every problem).
    """

    def __init__(self, model: mujoco.MjModel, source: str = "MJCF") -> None:
        self.model = model
        self._data = mujoco.MjData(model)
        self._check(model, source)
        self._ne = self._ne_expected()
        names = _named_ids(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        #: Names of the platform joints present, in the order of y.
        self.platform_names = tuple(n for n in PLATFORM_JOINT_NAMES if n in names)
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
    def _check(model: mujoco.MjModel, source: str) -> None:
        """Refuse a model outside the naming contract, naming every problem in one message."""
        problems = []
        names = _named_ids(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        simple = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))
        bad = [n for n, t in zip(names, model.jnt_type) if int(t) not in simple]
        if bad:
            problems.append("only hinge and slide joints are allowed, not " + ", ".join(bad))
        kinds = {"platform_x": mujoco.mjtJoint.mjJNT_SLIDE, "platform_z": mujoco.mjtJoint.mjJNT_SLIDE,
                 "platform_phi": mujoco.mjtJoint.mjJNT_HINGE}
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
        loops = (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD))
        if model.neq == 0 or any(int(t) not in loops for t in model.eq_type):
            problems.append("the loops must be closed by connect or weld equalities (and only those)")
        if problems:
            raise ModelError(f"{source}: not a closed-loop model: " + "; ".join(problems))

    # --------------------------------------------------------------------------- MuJoCo calls
    def _position(self, s: np.ndarray) -> mujoco.MjData:
        """MjData after MuJoCo's position stage at configuration s (kinematics, M, constraints)."""
        d = self._data
        d.qpos[:] = s
        d.qvel[:] = 0.0
        mujoco.mj_fwdPosition(self.model, d)
        if d.ne != self._ne:
            raise NumericalError(f"MuJoCo made {d.ne} equality rows, expected {self._ne}")
        return d

    def _ne_expected(self) -> int:
        sizes = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6}
        return int(sum(sizes[int(t)] for t, on in zip(self.model.eq_type, self.model.eq_active0) if on))

    def _raw_jacobian(self, d: mujoco.MjData) -> np.ndarray:
        return np.asarray(d.efc_J).reshape(-1, self.model.nv)[: d.ne]

    def _nonzero_rows(self) -> np.ndarray:
        """Equality rows of efc_J that are not identically zero (checked at 4 configurations)."""
        rng = np.random.default_rng(0)
        peak = np.zeros(self._ne_expected())
        for k in range(4):
            s = self.model.qpos0 + (0.0 if k == 0 else rng.uniform(-0.3, 0.3, self.model.nq))
            peak = np.maximum(peak, np.abs(self._raw_jacobian(self._position(s))).max(axis=1))
        return np.flatnonzero(peak > 1e-12)

    def constraint_jacobian(self, s: np.ndarray) -> np.ndarray:
        """Phi_s (m, nv): MuJoCo's loop-closure Jacobian at s without its identically zero rows, eq. (1)."""
        return self._raw_jacobian(self._position(np.asarray(s, dtype=float)))[self._rows].copy()

    def loop_residual(self, s: np.ndarray) -> np.ndarray:
        """Loop-closure residuals f(s) (m,) [m, rad] (MuJoCo's efc_pos of the kept rows)."""
        d = self._position(np.asarray(s, dtype=float))
        return np.asarray(d.efc_pos[: d.ne])[self._rows].copy()

    def degrees_of_freedom(self, s: np.ndarray | None = None) -> int:
        """nv - rank Phi_s at s (default: the home configuration qpos0)."""
        s = self.model.qpos0 if s is None else s
        return int(self.model.nv - np.linalg.matrix_rank(self.constraint_jacobian(s), tol=1e-9))

    # ----------------------------------------------------------------------------- kinematics
    def _close_loops(self, s: np.ndarray, free: np.ndarray, label: str) -> np.ndarray:
        """Newton's method on f(s) = 0 over the coordinates ``free``, the others held fixed at s.

        ``label`` names the fixed coordinates in error messages (their values are appended).
        """
        s = np.array(s, dtype=float)
        fixed = np.setdiff1d(np.arange(s.size), free)
        for _ in range(MAX_NEWTON_ITERATIONS):
            d = self._position(s)
            res = np.asarray(d.efc_pos[: d.ne])[self._rows]
            if not np.all(np.isfinite(res)):
                raise NumericalError(f"{label} {s[fixed]}: non-finite loop residual")
            if np.abs(res).max() <= CLOSURE_TOLERANCE:
                return s
            jac = self._raw_jacobian(d)[self._rows][:, free]
            try:
                s[free] -= _solve(jac, res, label)
            except NumericalError:
                raise NumericalError(f"{label} {s[fixed]}: singular configuration") from None
        raise NumericalError(f"{label} {s[fixed]}: the loops do not close (residual "
                             f"{np.abs(res).max():.3g}) - out of reach or singular")

    def joint_coordinates(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """All joint coordinates s (nv,) of the platform position y (k,) [m, rad], loops closed.

        Parameters
        ----------
        y : array_like, shape (k,)
            Platform coordinates.
        guess : array_like, shape (nv,), optional
            Start of Newton's method (default qpos0): picks the assembly mode.
        """
        s = np.array(self.model.qpos0 if guess is None else guess, dtype=float)
        s[self.platform_index] = np.asarray(y, dtype=float)
        return self._close_loops(s, self._other_index, "platform position")

    def inverse_kinematics(self, y: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Drive positions q (nu,) [m or rad] of the platform position y (k,)."""
        return self.joint_coordinates(y, guess)[self.drive_index]

    def forward_kinematics(self, q: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Platform position y (k,) of the drive positions q (nu,), loops closed from ``guess``."""
        s = np.array(self.model.qpos0 if guess is None else guess, dtype=float)
        s[self.drive_index] = np.asarray(q, dtype=float)
        free = np.setdiff1d(np.arange(self.model.nv), self.drive_index)
        return self._close_loops(s, free, "drive positions")[self.platform_index]

    def drive_jacobian(self, y: np.ndarray) -> np.ndarray:
        """J (nu, k) at the platform position y, with R^T T = J^T (dq/dy times each drive's gear)."""
        return self.terms(y, np.zeros(self.n_outputs)).drive_map.T.copy()

    def conditioning(self, y: np.ndarray) -> float:
        """Singularity measure in [0, 1]: 1/cond of the drive Jacobian at y."""
        sv = np.linalg.svd(self.drive_jacobian(y), compute_uv=False)
        return float(sv[-1] / sv[0])

    def check_workspace(self, y: np.ndarray, what: str = "target") -> None:
        """Raise ``WorkspaceError`` unless the loops close at y (k,), the drive joints stay in
        their ranges and the drive Jacobian is well conditioned (>= ``MIN_CONDITIONING``)."""
        y = np.asarray(y, dtype=float)
        names = ", ".join(self.output_names)
        if y.shape != (self.n_outputs,) or not np.all(np.isfinite(y)):
            raise WorkspaceError(f"{what} must be a finite platform position ({names}), got {y!r}")
        where = f"{what} (" + ", ".join(f"{v:.4f}" for v in y) + ")"
        try:
            s = self.joint_coordinates(y)
            c = self.conditioning(y)
        except NumericalError:
            raise WorkspaceError(f"{where} is outside the workspace: the loops do not close there") from None
        m = self.model
        for i, j in enumerate(m.actuator_trnid[:, 0]):
            lo, hi = m.jnt_range[j]
            if m.jnt_limited[j] and not lo <= s[self.drive_index[i]] <= hi:
                raise WorkspaceError(f"{where} is outside the workspace: drive{i + 1} would be at "
                                     f"{s[self.drive_index[i]]:.4f}, beyond its range [{lo:.4f}, {hi:.4f}]")
        if c < MIN_CONDITIONING:
            raise WorkspaceError(f"{where} is outside the workspace: too close to a singularity "
                                 f"(conditioning {c:.3f} < {MIN_CONDITIONING})")

    def point_terms(self, y: np.ndarray) -> None:
        """No compiled one-pass terms for a generic model (``RobotModel.point_terms`` has them)."""
        return None

    def null_space(self, s: np.ndarray) -> np.ndarray:
        """R = ds/dy (nv, k) at s: null-space basis of Phi_s with identity platform rows, eq. (2)."""
        return self._null_space(self.constraint_jacobian(s))[0]

    def _null_space(self, phi: np.ndarray, extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """R (nv, k), eq. (2), and the solution x (nv,) of Phi_s x = -extra with zero platform rows.

        Phi_o s_o' + Phi_y y' = 0 gives s_o' = -Phi_o^-1 Phi_y y' (Phi_o: the columns of the other
        coordinates, of full column rank away from singular configurations).
        """
        k = self.platform_index.size
        rhs = phi[:, self.platform_index]
        if extra is not None:
            rhs = np.column_stack([rhs, extra])
        sol = _solve(phi[:, self._other_index], rhs, "null space of the loop-closure Jacobian")
        r = np.zeros((self.model.nv, k))
        r[self._other_index] = -sol[:, :k]
        r[self.platform_index] = np.eye(k)
        x = np.zeros(self.model.nv)
        if extra is not None:
            x[self._other_index] = -sol[:, k]
        return r, x

    def _phi_dot_sd(self, s: np.ndarray, sd: np.ndarray) -> np.ndarray:
        """Phi_s' s' (m,): the derivative of Phi_s along s', by a fourth-order central difference."""
        scale = float(np.abs(sd).max())
        if scale == 0.0:
            return np.zeros(self._rows.size)
        h = JACOBIAN_STEP / scale
        jac = {k: self.constraint_jacobian(s + k * h * sd) for k in (-2, -1, 1, 2)}
        dphi = (8.0 * (jac[1] - jac[-1]) - (jac[2] - jac[-2])) / (12.0 * h)
        return dphi @ sd

    # -------------------------------------------------------------------------------- dynamics
    def terms(self, y: np.ndarray, yd: np.ndarray, guess: np.ndarray | None = None) -> ModelTerms:
        """The terms of the reduced model at the platform state (y, y').

        Parameters
        ----------
        y, yd : array_like, shape (k,)
            Platform coordinates [m, rad] and velocities [m/s, rad/s].
        guess : array_like, shape (nv,), optional
            Start of the loop closure (default qpos0).
        """
        yd = np.asarray(yd, dtype=float)
        s = self.joint_coordinates(y, guess)  # leaves MuJoCo's data at s: Phi_s is read from it
        r = self._null_space(self._raw_jacobian(self._data)[self._rows])[0]
        return self.terms_at(s, r @ yd)

    def terms_at(self, s: np.ndarray, sd: np.ndarray) -> ModelTerms:
        """The terms of the reduced model at a closed-loop configuration s (nv,) and velocity s' (nv,)."""
        m, d = self.model, self._data
        s, sd = np.asarray(s, dtype=float), np.asarray(sd, dtype=float)
        phi_dot_sd = self._phi_dot_sd(s, sd)
        self._position(s)
        phi = self._raw_jacobian(d)[self._rows].copy()
        # R, and R' y' = s'' at y'' = 0 from Phi_s s'' = -Phi_s' s' (platform rows of s'' zero).
        r, rdot_yd = self._null_space(phi, phi_dot_sd)
        full_m = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full_m)
        mujoco.mj_fwdVelocity(m, d)  # at rest: gravity (and springs, if any)
        g_r = np.asarray(d.qfrc_passive) - np.asarray(d.qfrc_bias)
        d.qvel[:] = sd
        mujoco.mj_fwdVelocity(m, d)
        g0 = np.asarray(d.qfrc_passive) - np.asarray(d.qfrc_bias) - g_r  # velocity forces of (3)
        return ModelTerms(
            s=s, sd=sd, r=r, rdot_yd=rdot_yd,
            reduced_mass=r.T @ full_m @ r,                     # eq. (3)
            h=r.T @ (g0 - full_m @ rdot_yd),                   # eq. (5)
            gravity_force=r.T @ g_r,                           # F_g, eq. (4)
            drive_map=r.T @ self.transmission,                 # R^T T, eq. (4)
        )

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
        t = self.terms(y, yd)
        ginv = np.linalg.inv(t.reduced_mass)
        return ginv @ t.h, ginv

    def evaluate(self, y: np.ndarray, velocities: np.ndarray, guess: np.ndarray | None = None) -> PointEvaluation:
        """The reduced model at y (k,) for m velocities (m, k) in one pass (``PointEvaluation``)."""
        vel = np.atleast_2d(np.asarray(velocities, dtype=float))
        s = self.joint_coordinates(y, guess)
        r = self._null_space(self._raw_jacobian(self._data)[self._rows])[0]
        t0 = self.terms_at(s, np.zeros(self.model.nv))
        g = np.linalg.inv(t0.reduced_mass)
        f = np.array([g @ self.terms_at(s, r @ v).h if np.any(v) else np.zeros(self.n_outputs) for v in vel])
        return PointEvaluation(s=s, reduced_mass=t0.reduced_mass, g=g, drive_jacobian=t0.drive_map.T.copy(),
                               gravity_force=t0.gravity_force, f=f.reshape(vel.shape[0], self.n_outputs))

    def reduced_mass(self, y: np.ndarray) -> np.ndarray:
        """R^T M R (k, k) at y, eq. (3)."""
        return self.terms(y, np.zeros(self.n_outputs)).reduced_mass

    def gravity_force(self, y: np.ndarray) -> np.ndarray:
        """F_g = R^T g_r (k,) [N, N m] at the platform position y, eq. (4)."""
        return self.terms(y, np.zeros(len(self.platform_index))).gravity_force

    def acceleration(self, y: np.ndarray, yd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Platform acceleration y'' (k,) under drive inputs u (nu,), eqs. (4)-(5)."""
        t = self.terms(y, yd)
        return self.acceleration_of(t, u)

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
        t = self.terms(y, np.zeros(len(self.platform_index)))
        return self.distribute_with(t, force)

    @staticmethod
    def distribute_with(t: ModelTerms, force: np.ndarray) -> np.ndarray:
        """Eq. (6) from precomputed terms: u (nu,) for the resultant F (k,)."""
        b = t.drive_map
        return b.T @ np.linalg.solve(b @ b.T, np.asarray(force, dtype=float) - t.gravity_force)

    def internal_force(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The internal (antagonistic) part (nu,) of drive inputs u at y: its projection on the
        null space of R^T T; it moves nothing."""
        b = self.terms(y, np.zeros(len(self.platform_index))).drive_map
        u = np.asarray(u, dtype=float)
        return u - np.linalg.pinv(b) @ (b @ u)
