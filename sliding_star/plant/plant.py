"""The simulated plant: MuJoCo physics of the Sliding Star behind drives and sensors.

The plant steps MuJoCo at its physics timestep dt and holds the drive forces over the control
period Ts (zero-order hold, Ts a whole multiple of dt). Forces are saturated at the drive
limits. What a controller may see is ``measure()``: the drive encoders and the platform position
computed from them by forward kinematics. The true state (``platform_position`` and friends)
is there for metrics and recordings only.

Effects beyond the MJCF physics (``sliding_star.plant.effects.PlantEffects``, all off by default):
Dahl and LuGre friction of the drives (a force on each carriage updated at every physics step), encoder
resolution, seeded noise and delay, drive faults and payload changes at given times. Timed
events are applied by ``apply_events()`` at the start of the sampling instant they fall in;
it returns them so that a runner can log them and tell the controller of a fault.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sliding_star.model import kinematics as kin
from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.plant.effects import DahlFriction, PlantEffects, Sensor
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.plant.friction import LuGreFriction
from sliding_star.model.kinematics import Geometry
from sliding_star.builders.sliding_star_mjcf import Perturbation
from sliding_star.model.closed_form import RobotModel

#: Drive force constant k_F [N/A]: force = k_F * current (this project's choice, mjcf/README.md).
FORCE_CONSTANT = 25.0
#: Torque constant k_T [N m/A] of a rotary drive: torque = k_T * current (this project's choice, a
#: geared servo motor: the 40 N m limit of the generated rotary platform is 8 A; mjcf/README.md).
TORQUE_CONSTANT = 5.0
#: Winding resistance [ohm], for the copper-loss energy sum(R i^2 dt).
WINDING_RESISTANCE = 2.0


def drive_constants(drive_units: tuple[str, ...]) -> np.ndarray:
    """k_F [N/A] or k_T [N m/A] of each drive (nu,) from its unit ("N" or "N m"): i = u / k."""
    return np.array([TORQUE_CONSTANT if unit == "N m" else FORCE_CONSTANT for unit in drive_units])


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
class PlantEvent:
    """Something that happened to the plant at a sampling instant.

    Attributes
    ----------
    t : float
        Time [s].
    kind : str
        ``"fault"`` or ``"payload"``.
    text : str
        One line for logs and recordings.
    drive : int
        The failed drive (1..3) of a fault, else 0.
    fault : str
        ``"zero"`` or ``"stuck"`` for a fault, else ``""``.
    """

    t: float
    kind: str
    text: str
    drive: int = 0
    fault: str = ""


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the sensors give at one sampling instant.

    Attributes
    ----------
    t : float
        Time [s].
    q : ndarray, shape (nu,)
        Drive encoder readings [m or rad] (3 on Sliding Star).
    y : ndarray, shape (k,)
        Platform position from forward kinematics of q [m, rad] (the sensor's model).
    """

    t: float
    q: np.ndarray
    y: np.ndarray


class DriveEvents:
    """Timed drive faults and payload changes of a plant (Sliding Star's and ``GenericPlant``).

    The plant sets ``model``, ``data``, ``ts``, ``n_drives``, ``drive_units``, ``last_u``,
    ``_platform_body``, ``_platform_mass`` (the compiled platform mass) and ``_payload0`` (the
    payload already in it), calls ``_schedule_events`` in ``reset`` and applies ``failed``,
    ``_working`` and ``_stuck`` to the drive inputs in ``step``.
    """

    def _schedule_events(self, effects: PlantEffects) -> None:
        """Restore the compiled platform mass and schedule the effects' faults and payload changes."""
        self.model.body_mass[self._platform_body] = self._platform_mass
        timed = [(f.time, 0, f) for f in effects.faults] + [(c.time, 1, c) for c in effects.payload_changes]
        self._pending = sorted(timed, key=lambda e: (e[0], e[1]))
        self.events: list[PlantEvent] = []
        self.failed: dict[int, str] = {}  # drive number -> fault kind
        self._stuck = np.zeros(self.n_drives)
        self._working = np.ones(self.n_drives)

    def apply_events(self) -> list[PlantEvent]:
        """Apply the faults and payload changes due by now (time >= their time - Ts/2).

        Returns
        -------
        list of PlantEvent
            The events applied in this call (also appended to ``events``).
        """
        now = float(self.data.time)
        out = []
        while self._pending and self._pending[0][0] <= now + 0.5 * self.ts:
            _, order, ev = self._pending.pop(0)
            if order == 0:
                out.append(self.fail_drive(ev.drive, ev.kind))
            else:
                out.append(self.set_payload(ev.payload))
        return out

    def next_event_time(self) -> float:
        """Time [s] of the next pending fault or payload change (inf if none): ``apply_events``
        applies it once ``time + Ts/2`` reaches it."""
        return self._pending[0][0] if self._pending else math.inf

    def fail_drive(self, drive: int, kind: str = "zero") -> PlantEvent:
        """Drive ``drive`` (1..nu) fails now: its force (torque) becomes zero (``"zero"``) or stays
        at the value last applied (``"stuck"``) from the next ``step`` on."""
        n = self.n_drives
        if isinstance(drive, bool) or drive not in range(1, n + 1):
            span = "1, 2 or 3" if n == 3 else f"1..{n}"
            raise ParameterError(f"faulty drive must be {span}, got {drive!r}")
        if kind not in ("zero", "stuck"):
            raise ParameterError(f"fault kind must be 'zero' or 'stuck', got {kind!r}")
        drive = int(drive)
        i = drive - 1
        self.failed[drive] = kind
        self._working[i] = 0.0
        self._stuck[i] = self.last_u[i] if kind == "stuck" else 0.0
        unit = self.drive_units[i]
        word = "force" if unit == "N" else "torque"
        what = f"{word} drops to zero" if kind == "zero" else f"{word} stuck at {self._stuck[i]:.2f} {unit}"
        ev = PlantEvent(self.time, "fault", f"fault: drive{drive} fails ({kind}): {what}", drive=drive, fault=kind)
        self.events.append(ev)
        return ev

    def set_payload(self, payload: float) -> PlantEvent:
        """The payload at the platform becomes ``payload`` [kg] (replacing the compiled one)."""
        payload = float(payload)
        if not (np.isfinite(payload) and payload >= 0.0):
            raise ParameterError(f"payload must be a mass >= 0 kg, got {payload!r}")
        base = self._platform_mass - self._payload0
        self.model.body_mass[self._platform_body] = base + payload
        ev = PlantEvent(self.time, "payload", f"payload becomes {payload:g} kg")
        self.events.append(ev)
        return ev


class Plant(DriveEvents):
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
    effects : PlantEffects, optional
        Friction hysteresis, sensor imperfections, faults, payload changes (default: none).
        With payload changes the plant works on its own copy of ``model``.
    """

    def __init__(self, model: mujoco.MjModel, ts: float = 0.002, sensor_geometry: Geometry | None = None,
                 effects: PlantEffects | None = None) -> None:
        mjcf.check_contract(model)
        self.effects = effects if effects is not None else PlantEffects()
        if not isinstance(self.effects, PlantEffects):
            raise ParameterError(f"effects must be a PlantEffects, got {type(self.effects).__name__}")
        if self.effects.payload_changes:
            model = copy.copy(model)  # payload changes edit body_mass: never touch the caller's model
        self.model = model
        self.data = mujoco.MjData(model)
        self.ts = float(ts)
        self.dt = float(model.opt.timestep)
        self.n_sub = substeps(self.ts, self.dt)
        self.geometry = Geometry.from_model(model)
        self.sensor_geometry = sensor_geometry if sensor_geometry is not None else self.geometry
        self.force_limit = self.geometry.force_limit.copy()
        self._act_qadr = self.geometry.qadr_drive
        # The robot-family interface (as ``GenericPlant``): sizes, qpos addresses, the offset of
        # the platform position from its joints.
        self.n_drives, self.n_outputs = 3, 2
        self.drive_units = ("N", "N", "N")
        self.drive_index = np.asarray(self.geometry.qadr_drive).copy()
        self.platform_index = np.asarray(self.geometry.qadr_platform).copy()
        self.platform_offset = np.asarray(self.geometry.platform_offset, dtype=float).copy()
        self._true_model: RobotModel | None = None
        # The encoders' qpos addresses as a slice where they are evenly spaced (reads faster).
        a = [int(i) for i in self._act_qadr]
        gaps = {b - c for b, c in zip(a[1:], a)}
        self._encoders = slice(a[0], a[-1] + 1, a[1] - a[0]) if len(gaps) == 1 and a[1] > a[0] else self._act_qadr
        self._tip_sites = [model.site(n).id for n in mjcf.TIP_SITES]
        self._platform_site = model.site(mjcf.PLATFORM).id
        self._platform_body = model.body(mjcf.PLATFORM).id
        self.max_loop_violation = 0.0
        self._limit = [float(v) for v in self.force_limit]
        self._bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        self._sensor_fk = kin.ForwardKinematics(self.sensor_geometry)
        motors = mjcf.motor_joint_ids(model)
        self._motor_qadr = {i: int(model.jnt_qposadr[j]) for i, j in motors.items()}
        self._drive_dof = [int(model.jnt_dofadr[model.joint(n).id]) for n in mjcf.DRIVE_JOINTS]
        self._platform_mass = float(model.body_mass[self._platform_body])
        self._payload0 = self.effects.initial_payload  # payload already in the compiled platform mass
        self.effects.lugre.check_step(self.dt)
        for f in self.effects.faults:
            if f.drive > 3:
                raise ParameterError(f"faulty drive must be 1, 2 or 3, got {f.drive}")
        self.reset()

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path | None = None,
        perturbation: Perturbation | None = None,
        ts: float = 0.002,
        dt: float | None = None,
        sensor_geometry: Geometry | None = None,
        effects: PlantEffects | None = None,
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
        sensor_geometry, effects
            As in ``Plant``.
        """
        model = mjcf.load_model(path, perturbation)
        if dt is not None:
            model.opt.timestep = float(dt)
        return cls(model, ts=ts, sensor_geometry=sensor_geometry, effects=effects)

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
        fx = self.effects
        self._schedule_events(fx)
        self._dahl = DahlFriction(fx.hysteresis) if fx.hysteresis.enabled else None
        if self._dahl is not None:
            self._dahl.reset(self.data.qpos[self._act_qadr])
        self._lugre = LuGreFriction(fx.lugre, self.dt) if fx.lugre.enabled else None
        self._sensor = None if fx.sensors.ideal else Sensor(fx.sensors, fx.rng())

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def true_model(self) -> RobotModel:
        """The closed-form model of the plant's own (true) geometry, for metrics (made once)."""
        if self._true_model is None:
            self._true_model = RobotModel(self.geometry)
        return self._true_model

    def loop_violation(self) -> float:
        """Largest distance between connected points (arm tip - platform) [m] at the current
        state (the kinematics are kept current by ``reset`` and ``step``); one read of the site
        positions, on floats (it runs at every physics step)."""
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

    def encoder_positions(self) -> np.ndarray:
        """What ideal encoders read (3,) [m]: the carriages, or with backlash and
        ``encoder = "motor"`` the motors (carriage + motor displacement in the gap)."""
        q = self.data.qpos[self._act_qadr].copy()
        if self._motor_qadr and self.effects.sensors.encoder == "motor":
            for i, adr in self._motor_qadr.items():
                q[i - 1] += self.data.qpos[adr]
        return q

    def measure(self) -> Measurement:
        """Sensor readings at the current time: drive encoders (with resolution, noise and delay
        if configured) and the platform by forward kinematics of the encoders. ``t`` is the time
        the readings were taken (earlier than now with a delay)."""
        if self._sensor is None and not self._motor_qadr:
            q = self.data.qpos[self._encoders].copy()  # = qpos[qadr_drive]
            return Measurement(float(self.data.time), q, self._sensor_fk(q))
        q = self.encoder_positions()
        t = float(self.data.time)
        if self._sensor is not None:
            t, q = self._sensor.read(t, q)
        return Measurement(t=t, q=q, y=self._sensor_fk(q))

    # ---------------------------------------------------------------------------------- step
    def saturate(self, u: np.ndarray) -> np.ndarray:
        """Clip drive forces u (3,) [N] to the drive limits [-limit, limit] (on floats)."""
        u0, u1, u2 = np.asarray(u, dtype=float).tolist()
        l0, l1, l2 = self._limit
        return np.array([min(max(u0, -l0), l0), min(max(u1, -l1), l1), min(max(u2, -l2), l2)])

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
        applied = self.saturate(u)
        if self.failed:
            applied = applied * self._working + self._stuck
        m, d = self.model, self.data
        d.ctrl[:] = applied
        worst = 0.0
        step, kinematics, violation = mujoco.mj_step, mujoco.mj_kinematics, self.loop_violation
        dahl, lugre, dof = self._dahl, self._lugre, self._drive_dof
        for _ in range(self.n_sub):
            # Dahl and LuGre friction forces on each carriage, updated every physics step
            if lugre is not None:
                f = lugre.update(d.qvel[dof].tolist())
                d.qfrc_applied[dof] = f if dahl is None else dahl.update(d.qpos[self._act_qadr]) + f
            elif dahl is not None:
                d.qfrc_applied[dof] = dahl.update(d.qpos[self._act_qadr])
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
