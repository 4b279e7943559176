"""The simulated plant: MuJoCo physics of the Sliding Star behind drives and sensors.

The plant steps MuJoCo at its physics timestep dt and holds the drive forces over the control
period Ts (zero-order hold, Ts a whole multiple of dt). Forces are saturated at the drive
limits. What a controller may see is ``measure()``: the drive encoders and the platform position
computed from them by forward kinematics. The true state (``platform_position`` and friends)
is there for metrics and recordings only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sliding_star import kinematics as kin
from sliding_star import mjcf
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.kinematics import Geometry
from sliding_star.mjcf import Perturbation

#: Drive force constant k_F [N/A]: force = k_F * current (this project's choice, mjcf/README.md).
FORCE_CONSTANT = 25.0
#: Winding resistance [ohm], for the copper-loss energy sum(R i^2 dt).
WINDING_RESISTANCE = 2.0


def substeps(ts: float, dt: float) -> int:
    """Number of physics steps per control period; raises unless Ts is a multiple of dt.

    Parameters
    ----------
    ts : float
        Control (sampling) period [s], > 0.
    dt : float
        Physics timestep [s], > 0.
    """
    if not (np.isfinite(ts) and ts > 0):
        raise ParameterError(f"Ts must be a positive number of seconds, got {ts}")
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"physics dt must be a positive number of seconds, got {dt}")
    n = round(ts / dt)
    if n < 1 or abs(n * dt - ts) > 1e-9 * ts:
        raise ParameterError(f"Ts = {ts} s must be a whole multiple of the physics dt = {dt} s")
    return n


@dataclass(frozen=True)
class Measurement:
    """What the sensors give at one sampling instant.

    Attributes
    ----------
    t : float
        Time [s].
    q : ndarray, shape (3,)
        Drive encoder readings [m].
    y : ndarray, shape (2,)
        Platform position from forward kinematics of q [m] (nominal geometry).
    """

    t: float
    q: np.ndarray
    y: np.ndarray


class Plant:
    """MuJoCo simulation of the Sliding Star with zero-order-hold drives and sensors.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled plant model (possibly perturbed).
    ts : float
        Control period [s]; a whole multiple of ``model.opt.timestep``.
    sensor_geometry : Geometry, optional
        Geometry used by the forward kinematics of the platform sensor; by default the plant's
        own. Pass the nominal geometry to model a controller that computes y from encoders with
        its own (possibly wrong) calibration.
    """

    def __init__(self, model: mujoco.MjModel, ts: float = 0.002, sensor_geometry: Geometry | None = None) -> None:
        mjcf.check_contract(model)
        self.model = model
        self.data = mujoco.MjData(model)
        self.ts = float(ts)
        self.dt = float(model.opt.timestep)
        self.n_sub = substeps(self.ts, self.dt)
        self.geometry = Geometry.from_model(model)
        self.sensor_geometry = sensor_geometry if sensor_geometry is not None else self.geometry
        self.force_limit = self.geometry.force_limit.copy()
        self._act_qadr = self.geometry.qadr_drive
        self._tip_sites = [model.site(n).id for n in mjcf.TIP_SITES]
        self._platform_site = model.site(mjcf.PLATFORM).id
        self._platform_body = model.body(mjcf.PLATFORM).id
        self.max_loop_violation = 0.0
        self._limit = [float(v) for v in self.force_limit]
        self._bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        self._sensor_fk = kin.ForwardKinematics(self.sensor_geometry)
        self.reset()

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path | None = None,
        perturbation: Perturbation | None = None,
        ts: float = 0.002,
        dt: float | None = None,
        sensor_geometry: Geometry | None = None,
    ) -> "Plant":
        """Load (and perturb) an MJCF and make a plant of it.

        Parameters
        ----------
        path : str or Path, optional
            MJCF file (default ``mjcf/scene.xml``).
        perturbation : Perturbation, optional
            How the plant differs from the nominal file.
        ts : float
            Control period [s].
        dt : float, optional
            Physics timestep [s] (default: the MJCF's, 0.5 ms).
        """
        model = mjcf.load_model(path, perturbation)
        if dt is not None:
            model.opt.timestep = float(dt)
        return cls(model, ts=ts, sensor_geometry=sensor_geometry)

    # --------------------------------------------------------------------------------- state
    def reset(self, y0: np.ndarray = (0.0, 0.0), yd0: np.ndarray = (0.0, 0.0)) -> None:
        """Put the platform at y0 [m] with velocity yd0 [m/s], loops closed exactly.

        Uses the plant's own (true) geometry, so a perturbed plant starts consistent.
        """
        mujoco.mj_resetData(self.model, self.data)
        y0 = np.asarray(y0, dtype=float)
        kin.check_workspace(self.geometry, y0, "initial platform position")
        self.data.qpos[:] = kin.joint_coordinates(self.geometry, y0)
        jq, jphi = kin.leg_jacobians(self.geometry, kin.leg_state(self.geometry, y0))
        qvel = np.zeros(self.model.nv)
        yd0 = np.asarray(yd0, dtype=float)
        qvel[self.geometry.qadr_drive] = jq @ yd0
        qvel[self.geometry.qadr_arm] = jphi @ yd0
        qvel[self.geometry.qadr_platform] = yd0
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)
        self.max_loop_violation = self.loop_violation()
        self.step_loop_violation = self.max_loop_violation
        self.last_u = np.zeros(3)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def loop_violation(self) -> float:
        """Largest distance between connected points (arm tip - platform) [m] at the current
        state (the kinematics are kept current by ``reset`` and ``step``)."""
        p = self.data.site_xpos[self._platform_site]
        return float(max(np.linalg.norm(self.data.site_xpos[i] - p) for i in self._tip_sites))

    def _loop_violation_fast(self) -> float:
        """``loop_violation`` on plain floats (one read of the site positions), same value."""
        xpos = self.data.site_xpos.tolist()
        px, py, pz = xpos[self._platform_site]
        worst = 0.0
        for i in self._tip_sites:
            tx, ty, tz = xpos[i]
            dx, dy, dz = tx - px, ty - py, tz - pz
            worst = max(worst, dx * dx + dy * dy + dz * dz)
        return math.sqrt(worst)

    def platform_position(self) -> np.ndarray:
        """True platform position (2,) [m] from the platform joints (for metrics, not control)."""
        g = self.geometry
        return self.data.qpos[g.qadr_platform] + g.platform_offset

    def platform_velocity(self) -> np.ndarray:
        """True platform velocity (2,) [m/s] (for metrics, not control)."""
        return self.data.qvel[self.geometry.qadr_platform].copy()

    def drive_positions(self) -> np.ndarray:
        """True drive positions (3,) [m]."""
        return self.data.qpos[self._act_qadr].copy()

    def measure(self) -> Measurement:
        """Sensor readings at the current time: drive encoders and the platform by forward
        kinematics of the encoders."""
        q = self.data.qpos[self._act_qadr]
        return Measurement(t=float(self.data.time), q=q, y=self._sensor_fk(q))

    # ---------------------------------------------------------------------------------- step
    def saturate(self, u: np.ndarray) -> np.ndarray:
        """Clip drive forces (3,) [N] to the drive limits."""
        return np.clip(u, -self.force_limit, self.force_limit)

    def step(self, u: np.ndarray) -> np.ndarray:
        """Hold drive forces u (3,) [N] over one control period Ts.

        Returns
        -------
        ndarray, shape (3,)
            The forces actually applied (after saturation) [N].

        Raises
        ------
        NumericalError
            If u is not finite or the physics becomes unstable.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (3,) or not np.isfinite(u).all():
            raise NumericalError(f"drive forces must be 3 finite numbers in N, got {u!r} at t = {self.time:.4f} s")
        u0, u1, u2 = u.tolist()
        l0, l1, l2 = self._limit
        # Saturation (``saturate``) on floats: clip to [-limit, limit].
        applied = np.array([min(max(u0, -l0), l0), min(max(u1, -l1), l1), min(max(u2, -l2), l2)])
        m, d = self.model, self.data
        d.ctrl[:] = applied
        worst = 0.0
        step, kinematics, violation = mujoco.mj_step, mujoco.mj_kinematics, self._loop_violation_fast
        for _ in range(self.n_sub):
            step(m, d)
            # After mj_step the kinematics describe an earlier stage: recompute them at the new
            # state so that every physics step's loop closure is measured.
            kinematics(m, d)
            v = violation()
            if v > worst:
                worst = v
        if d.warning[self._bad_qacc].number > 0 or not np.isfinite(d.qpos).all():
            raise NumericalError(f"the physics became unstable at t = {self.time:.4f} s")
        self.step_loop_violation = worst
        self.max_loop_violation = max(self.max_loop_violation, worst)
        self.last_u = applied
        return applied

    def set_platform_force(self, force: np.ndarray) -> None:
        """Apply an external force (2,) [N] in x, z at the platform (a disturbance), held until
        changed."""
        f = np.asarray(force, dtype=float)
        self.data.xfrc_applied[self._platform_body, :] = 0.0
        self.data.xfrc_applied[self._platform_body, [0, 2]] = f

    def current(self, u: np.ndarray) -> np.ndarray:
        """Drive currents [A] for drive forces u [N]: i = u / k_F."""
        return np.asarray(u) / FORCE_CONSTANT
