"""The simulated plant of any robot of the family: MuJoCo physics behind drives and sensors.

The plant steps MuJoCo at its physics timestep dt and holds the drive inputs over the control
period Ts (zero-order hold, Ts a whole multiple of dt). Inputs are saturated at the drive
limits: nu drives, forces [N] on prismatic drives, torques [N m] on rotary ones. What a
controller may see is ``measure()``: the drive encoders and the platform position y (k,)
[m, rad] computed from them by the forward kinematics of a *sensor model* (the controllers'
nominal calibration, or the plant's own). The true state (``platform_position`` and friends)
is there for metrics and recordings only.

The plant works from two models of the model protocol (``sliding_star.model.protocol``): its
own *true model* (the plant's geometry in the plant's own coordinates), whose
``joint_coordinates`` and null space put the platform at y0 with its loops closed at ``reset``,
and the sensor model, whose ``forward_kinematics`` turns encoder readings into y. Sliding Star's
closed form is a fast path of its model, not a second plant: its compiled forward kinematics
(``sliding_star.model.kinematics.ForwardKinematics``) serve the sensor, and its platform
position is the platform site's. The loop closure (the largest gap of any loop closure: the two
points of a ``<connect>``, a weld's frames, a joint equality's residual) is measured at every
physics step (``sliding_star.plant.gauges.LoopGauge``; on floats where every loop is a connect
between sites, else from MuJoCo's equality rows), and the whole control period runs in one C
call (``sliding_star.plant.compiled``). A user's file whose outputs are a site's coordinates has an output body
(``sliding_star.builders.user_mjcf``): the plant switches its equality off and keeps its
coordinates at the site's (``sliding_star.plant.gauges.OutputBody``), so y is read from qpos as
for any robot; its payload sits in a body of its own at the output point.

Effects beyond the MJCF physics (``sliding_star.plant.effects.PlantEffects``, all off by default),
on every robot in its drives' units: Dahl and LuGre friction of the drives (a force or torque on
each drive joint updated at every physics step), encoder resolution, seeded noise and delay,
drive faults and payload changes at given times. Backlash is in the MJCF (a motor body per drive
with a gap); encoders read the drive joints or, with ``encoder = "motor"``, the motors. Timed
events are applied by ``apply_events()`` at the start of the sampling instant they fall in; it
returns them so that a runner can log them and tell the controller of a fault.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sliding_star.builders import sliding_star_mjcf as mjcf
from sliding_star.builders.sliding_star_mjcf import Perturbation
from sliding_star.builders.user_mjcf import PAYLOAD_BODY, platform_body
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.model import kinematics as kin
from sliding_star.model.closed_form import RobotModel
from sliding_star.model.kinematics import Geometry
from sliding_star.model.mjcf_model import PLATFORM_JOINT_NAMES, GenericModel
from sliding_star.model.protocol import Model
from sliding_star.plant import compiled
from sliding_star.plant.effects import DahlFriction, PlantEffects, Sensor
from sliding_star.plant.events import DriveEvents, PlantEvent
from sliding_star.plant.friction import LuGreFriction
from sliding_star.plant.gauges import LoopGauge, OutputBody

__all__ = ["FORCE_CONSTANT", "TORQUE_CONSTANT", "WINDING_RESISTANCE", "Measurement", "Plant", "PlantEvent",
           "SensorKinematics", "drive_constants", "substeps"]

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


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the sensors give at one sampling instant.

    Attributes
    ----------
    t : float
        Time [s].
    q : ndarray, shape (nu,)
        Drive encoder readings [m or rad].
    y : ndarray, shape (k,)
        Platform position from forward kinematics of q [m, rad] (the sensor's model).
    """

    t: float
    q: np.ndarray
    y: np.ndarray


def closed_form(model: Any) -> Geometry | None:
    """The closed-form geometry of a model (Sliding Star's ``RobotModel``), or None."""
    geometry = getattr(model, "geometry", None)
    return geometry if isinstance(geometry, Geometry) else None


class SensorKinematics:
    """The platform position y (k,) from encoder readings q (nu,) with a sensor model.

    The model's fastest path: Sliding Star's compiled forward kinematics of its geometry; a
    ``GenericModel``'s loop closure warm-started from its last solution (``reset`` starts it at
    the configuration of y0); else the protocol's ``forward_kinematics``.

    Parameters
    ----------
    model : Model
    """

    def __init__(self, model: Model) -> None:
        self.model = model
        geometry = closed_form(model)
        self._closed = kin.ForwardKinematics(geometry) if geometry is not None else None
        self._warm = hasattr(model, "forward_configuration")  # a closure warm-started from a guess
        self._guess: np.ndarray | None = None
        #: The callable q -> y to use (the compiled closed form itself where there is one).
        self.function = self._closed if self._closed is not None else self

    def reset(self, y0: np.ndarray) -> None:
        """Start a warm-started closure at the configuration of y0 (k,)."""
        if self._warm:
            self._guess = self.model.joint_coordinates(y0)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """y (k,) [m, rad] of drive positions q (nu,) [m or rad]."""
        if self._closed is not None:
            return self._closed(q)
        if self._warm:
            s = self.model.forward_configuration(q, self._guess)
            self._guess = s
            return s[self.model.platform_index]
        return self.model.forward_kinematics(q)


def _name(model: mujoco.MjModel) -> str:
    return model.names[: model.names.index(b"\0")].decode() or "MJCF"


def _drive_joints(model: mujoco.MjModel) -> tuple[list[int], dict[int, int]]:
    """The drive joint of each actuator (nu,) and the backlash motor joints {drive number: joint}.

    An actuator on a joint drives that joint; one on a site (backlash) drives the site's motor
    body, whose parent (the carriage, the first link) holds the drive joint.
    """
    joints, motors = [], {}
    for a in range(model.nu):
        target = int(model.actuator_trnid[a, 0])
        if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            joints.append(target)
            continue
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_SITE):
            raise ParameterError(f"{_name(model)}: actuator {a + 1} must act on a joint or a backlash motor's site")
        motor = int(model.site_bodyid[target])
        parent = int(model.body_parentid[motor])
        if model.body_jntnum[motor] != 1 or model.body_jntnum[parent] < 1:
            raise ParameterError(f"{_name(model)}: actuator {a + 1} acts on a site whose body is not a backlash motor "
                                 "(one joint, on a body with a joint)")
        joints.append(int(model.body_jntadr[parent]))
        motors[a + 1] = int(model.body_jntadr[motor])
    return joints, motors


def _evenly_spaced(index: np.ndarray) -> slice | np.ndarray:
    """A slice for qpos addresses that are evenly spaced and increasing (reads faster), else the index."""
    a = [int(i) for i in index]
    gaps = {b - c for b, c in zip(a[1:], a)}
    return slice(a[0], a[-1] + 1, a[1] - a[0]) if len(a) > 1 and len(gaps) == 1 and a[1] > a[0] else index


class Plant(DriveEvents):
    """MuJoCo simulation of a closed-loop robot with zero-order-hold drives and sensors.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled plant model (possibly perturbed): loops closed by ``<connect>`` equalities
        between sites, the platform on the joints ``platform_x``, ``platform_z`` (and
        ``platform_phi``), one actuator per drive on its joint (or on a backlash motor's site).
    ts : float
        Control period [s]; a whole multiple of ``model.opt.timestep``.
    sensor_model : Model, optional
        Model of the sensor's forward kinematics (default: ``true_model``). Pass the nominal
        model to model a controller that computes y from encoders with its own calibration.
    effects : PlantEffects, optional
        Friction, sensor imperfections, faults, payload changes (default: none). With payload
        changes the plant works on its own copy of ``model``.
    true_model : Model, optional
        The model of the plant's own geometry in its own coordinates (its ``joint_coordinates``
        are this model's qpos), for the reset and the metrics; default ``GenericModel(model)``.
        ``sliding_star.robots.registry`` passes each robot's (Sliding Star: its closed form).

    Raises
    ------
    ParameterError
        A sensor model with other drives or outputs, per-drive effects of the wrong count, a
        faulty drive beyond the drives, a Ts that is not a multiple of dt (one line each).
    """

    def __init__(self, model: mujoco.MjModel, ts: float = 0.002, sensor_model: Model | None = None,
                 effects: PlantEffects | None = None, true_model: Model | None = None) -> None:
        self.effects = effects if effects is not None else PlantEffects()
        if not isinstance(self.effects, PlantEffects):
            raise ParameterError(f"effects must be a PlantEffects, got {type(self.effects).__name__}")
        if self.effects.payload_changes:
            model = copy.copy(model)  # payload changes edit body_mass: never touch the caller's model
        self.model, self.data = model, mujoco.MjData(model)
        #: The plant's own model (its true geometry): the reset and the metrics.
        self.true_model = true_model if true_model is not None else GenericModel(model, f"{_name(model)} plant")
        self.sensor_model = sensor_model if sensor_model is not None else self.true_model
        tm, sm = self.true_model, self.sensor_model
        if (sm.n_drives, sm.n_outputs) != (tm.n_drives, tm.n_outputs) or tm.n_drives != model.nu:
            raise ParameterError(f"sensor model '{sm.name}' has {sm.n_drives} drives and {sm.n_outputs} outputs, "
                                 f"the plant {tm.n_drives} ({model.nu} actuators) and {tm.n_outputs}")
        self.ts, self.dt = float(ts), float(model.opt.timestep)
        self.n_sub = substeps(self.ts, self.dt)
        self.n_drives, self.n_outputs = int(tm.n_drives), int(tm.n_outputs)
        self.output_names, self.drive_units = tuple(tm.output_names), tuple(tm.drive_units)
        self.force_limit = np.asarray(tm.force_limit, dtype=float).copy()
        self._limit = [float(v) for v in self.force_limit]
        #: Drive constant k_F [N/A] or k_T [N m/A] of each drive (``current``).
        self.drive_constant = drive_constants(self.drive_units)
        self._layout(model)
        self._sensor_fk = SensorKinematics(sm)
        self._fk = self._sensor_fk.function
        payload = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY)
        #: The body a payload and an external force act on (a user file's payload body at its output point).
        self._platform_body = payload if payload >= 0 else platform_body(model)
        if self._platform_body < 0:
            raise ParameterError(f"{_name(model)}: the plant needs a platform body (platform joints or an output site)")
        self._platform_mass = float(model.body_mass[self._platform_body])
        self._payload0 = self.effects.initial_payload  # payload already in the compiled platform mass
        self._bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        self.effects.check_drives(self.n_drives, tm.name)
        self.effects.lugre.check_step(self.dt)
        self.max_loop_violation = 0.0
        self.reset()

    def _layout(self, model: mujoco.MjModel) -> None:
        """Where the drives, motors, platform and loops sit in the model's qpos and sites."""
        joints, motors = _drive_joints(model)
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
        wanted = tuple(getattr(self.true_model, "platform_names", ()))
        wanted = wanted or tuple(n for n in PLATFORM_JOINT_NAMES if n in names)
        platform = [names.index(n) for n in wanted if n in names]
        if len(platform) != self.n_outputs:
            raise ParameterError(f"{_name(model)}: the plant needs {self.n_outputs} platform joints "
                                 f"({', '.join(wanted[:self.n_outputs])}), found {len(platform)}")
        #: qpos (= qvel) addresses of the drive joints (in actuator order) and of the platform coordinates.
        self.drive_index = np.array([model.jnt_qposadr[j] for j in joints])
        self.platform_index = np.array([model.jnt_qposadr[j] for j in platform])
        geometry = closed_form(self.true_model)
        #: y = qpos[platform_index] + platform_offset (Sliding Star: its platform site; else zero).
        self.platform_offset = (np.asarray(geometry.platform_offset, dtype=float).copy() if geometry is not None
                                else np.zeros(self.n_outputs))
        self._drive_qadr = self.drive_index
        self._encoders = _evenly_spaced(self.drive_index)
        self._drive_dof = [int(model.jnt_dofadr[j]) for j in joints]
        self._motor_qadr = {i: int(model.jnt_qposadr[j]) for i, j in motors.items()}
        #: The output body of a user file whose outputs are a site's (inactive otherwise).
        self._output = OutputBody(model, self.data)
        #: The loop closure of every loop at the current kinematics [m].
        self.loop_violation = LoopGauge(model, self.data)
        #: The control period in C (``sliding_star.plant.compiled``), or None: the Python loop.
        self.compiled = compiled.stepper(model, self.data, self.n_sub, self.loop_violation.pairs, self.force_limit,
                                        self.loop_violation.rows)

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
        """Load (and perturb) a Sliding Star MJCF and make its plant, with the closed form of its
        own geometry as the true model.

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
        sensor_geometry : Geometry, optional
            Geometry of the sensor's forward kinematics (default: the plant's own).
        effects : PlantEffects, optional
            As in ``Plant``.
        """
        model = mjcf.load_model(path, perturbation)
        if dt is not None:
            model.opt.timestep = float(dt)
        sensor = RobotModel(sensor_geometry) if sensor_geometry is not None else None
        return cls(model, ts=ts, sensor_model=sensor, effects=effects, true_model=RobotModel(Geometry.from_model(model)))

    # --------------------------------------------------------------------------------- state
    def reset(self, y0: np.ndarray | None = None, yd0: np.ndarray | None = None) -> None:
        """Put the platform at y0 (k,) [m, rad] with velocity yd0 (k,), loops closed exactly
        (the plant's own model, so a perturbed plant starts consistent; default: home at rest)."""
        k, tm = self.n_outputs, self.true_model
        y0 = np.zeros(k) if y0 is None else np.asarray(y0, dtype=float)
        yd0 = np.zeros(k) if yd0 is None else np.asarray(yd0, dtype=float)
        if yd0.shape != (k,) or not np.all(np.isfinite(yd0)):
            raise ParameterError(f"initial platform velocity must be {k} finite numbers, got {yd0!r}")
        mujoco.mj_resetData(self.model, self.data)
        self._output.reset()
        tm.check_workspace(y0, "initial platform position")
        s = tm.joint_coordinates(y0)
        self.data.qpos[:] = s
        self.data.qvel[:] = tm.null_space(y0) @ yd0 if yd0.any() else 0.0  # s' = R y', eq. (2)
        mujoco.mj_forward(self.model, self.data)
        self.max_loop_violation = self.loop_violation()
        self.step_loop_violation = self.max_loop_violation
        self.last_u = np.zeros(self.n_drives)
        fx, n, robot = self.effects, self.n_drives, tm.name
        self._schedule_events(fx)
        self._dahl = DahlFriction(fx.hysteresis, n, robot) if fx.hysteresis.enabled else None
        if self._dahl is not None:
            self._dahl.reset(self.data.qpos[self._drive_qadr])
        self._lugre = LuGreFriction(fx.lugre, self.dt, n, robot) if fx.lugre.enabled else None
        self._period = self.compiled if self._dahl is None and self._lugre is None else None
        self._sensor = None if fx.sensors.ideal else Sensor(fx.sensors, fx.rng())
        self._motor_encoders = list(self._motor_qadr.items()) if fx.sensors.encoder == "motor" else []
        self._plain_encoders = self._sensor is None and not self._motor_encoders
        self._sensor_fk.reset(y0)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def geometry(self) -> Geometry | None:
        """The closed-form geometry of the plant's true model (Sliding Star), else None."""
        return closed_form(self.true_model)

    def platform_position(self) -> np.ndarray:
        """True platform coordinates (k,) [m, rad] (for metrics, not control)."""
        return self.data.qpos[self.platform_index] + self.platform_offset

    def platform_velocity(self) -> np.ndarray:
        """True platform velocity (k,) [m/s, rad/s] (for metrics, not control)."""
        return self.data.qvel[self.platform_index]

    def encoder_positions(self) -> np.ndarray:
        """What ideal encoders read (nu,) [m or rad]: the drive joints, or with backlash and
        ``encoder = "motor"`` the motors (drive joint + motor displacement in the gap)."""
        q = self.data.qpos[self._encoders].copy()
        for i, adr in self._motor_encoders:
            q[i - 1] += self.data.qpos[adr]
        return q

    def measure(self) -> Measurement:
        """Sensor readings now: drive encoders (resolution, noise and delay if configured) and
        the platform by forward kinematics of the encoders with the sensor model (``t`` is the
        time the readings were taken: earlier than now with a delay)."""
        if self._plain_encoders:  # ideal encoders on the drive joints (the common case, kept lean)
            q = self.data.qpos[self._encoders].copy()
            return Measurement(float(self.data.time), q, self._fk(q))
        q, t = self.encoder_positions(), float(self.data.time)
        if self._sensor is not None:
            t, q = self._sensor.read(t, q)
        return Measurement(t, q, self._fk(q))

    def sensor_position(self, q: np.ndarray) -> np.ndarray:
        """The sensor model's platform position y (k,) of encoder readings q (nu,) (``measure``'s y)."""
        return self._fk(q)

    # ---------------------------------------------------------------------------------- step
    def saturate(self, u: np.ndarray) -> np.ndarray:
        """Clip drive inputs u (nu,) to the limits [-limit, limit] (on floats)."""
        return np.array([min(max(v, -lim), lim) for v, lim in zip(np.asarray(u, dtype=float).tolist(), self._limit)])

    def step(self, u: np.ndarray) -> np.ndarray:
        """Hold drive inputs u (nu,) [N or N m] over one control period Ts; return those applied
        (after saturation and faults).

        The period runs in one C call (``sliding_star.plant.compiled``: the same operations, the
        same numbers) where it is built, for loops of any kind; with Dahl or
        LuGre friction (updated at every physics step in Python), or without the kernel, the
        Python loop of ``_python_period`` runs it.

        Raises
        ------
        NumericalError
            If u is not nu finite numbers, the physics becomes unstable or MuJoCo stops it with
            a fatal error (``mujoco.FatalError``: an arena too small for the model).
        """
        period = self._period
        try:
            if period is None:
                applied, worst = self._python_period(u)
            else:
                out = period.step(u, self._working, self._stuck) if self.failed else period.step(u)
                if out is None:  # not nu finite numbers: nothing stepped
                    self._check_inputs(np.asarray(u, dtype=float))
                applied, worst = out
        except mujoco.FatalError as exc:  # MuJoCo stopped (an arena too small for the model, ...)
            raise NumericalError(f"MuJoCo stopped the physics at t = {self.time:.4f} s: {exc} (for an arena "
                                 "too small: a larger <size memory=...> in the MJCF)") from None
        if worst < 0.0:
            self._unstable()
        self._output.sync()
        self.step_loop_violation = worst
        if worst > self.max_loop_violation:
            self.max_loop_violation = worst
        self.last_u = applied
        return applied

    def _check_inputs(self, u: np.ndarray) -> None:
        """Raise NumericalError unless u is nu finite numbers."""
        if u.shape != (self.n_drives,) or not np.isfinite(u).all():
            raise NumericalError(f"drive inputs must be {self.n_drives} finite numbers, got {u!r} "
                                 f"at t = {self.time:.4f} s")

    def _unstable(self) -> None:
        raise NumericalError(f"the physics became unstable at t = {self.time:.4f} s")

    def _python_period(self, u: np.ndarray) -> tuple[np.ndarray, float]:
        """One control period in Python: the inputs applied (nu,) and the largest loop gap of its
        physics steps [m] (the friction of the drives updated before each)."""
        u = np.asarray(u, dtype=float)
        self._check_inputs(u)
        applied = self.saturate(u)
        if self.failed:
            applied = applied * self._working + self._stuck
        m, d = self.model, self.data
        d.ctrl[:] = applied
        worst = 0.0
        step, kinematics, violation = mujoco.mj_step, mujoco.mj_kinematics, self.loop_violation
        dahl, lugre, dof, drive = self._dahl, self._lugre, self._drive_dof, self._drive_qadr
        for _ in range(self.n_sub):
            # Dahl and LuGre friction forces (torques) on each drive, updated every physics step
            if lugre is not None:
                f = lugre.update(d.qvel[dof].tolist())
                d.qfrc_applied[dof] = f if dahl is None else dahl.update(d.qpos[drive]) + f
            elif dahl is not None:
                d.qfrc_applied[dof] = dahl.update(d.qpos[drive])
            step(m, d)
            # After mj_step the kinematics describe an earlier stage: recompute them at the new
            # state so that every physics step's loop closure is measured.
            kinematics(m, d)
            v = violation()
            if v > worst:
                worst = v
        if d.warning[self._bad_qacc].number > 0 or not math.isfinite(float(d.qpos.sum())):
            self._unstable()
        return applied, worst

    def set_platform_force(self, force: np.ndarray) -> None:
        """Apply an external force at the platform (a user file's output point), held until
        changed: (fx, fz) [N], or one value per platform coordinate: fx, fy, fz [N] along x, y, z
        and a torque [N m] about -y (counter-clockwise) for phi."""
        f = np.asarray(force, dtype=float)
        if f.shape not in ((2,), (self.n_outputs,)) or not np.all(np.isfinite(f)):
            raise ParameterError(f"platform force must be 2 or {self.n_outputs} finite numbers, got {force!r}")
        wrench = self.data.xfrc_applied[self._platform_body]
        wrench[:] = 0.0
        names = ("x", "z") if f.size == 2 else self.output_names
        for name, value in zip(names, f.tolist()):
            if name == "phi":
                wrench[4] = -value  # torque along -y
            else:
                wrench["xyz".index(name)] = value

    def current(self, u: np.ndarray) -> np.ndarray:
        """Drive currents [A] of drive inputs u (nu,) [N or N m]: u / k_F or u / k_T."""
        return np.asarray(u) / self.drive_constant
