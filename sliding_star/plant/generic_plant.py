"""The simulated plant of any robot of the family: MuJoCo physics behind drives and sensors.

The same public interface as Sliding Star's ``sliding_star.plant.plant.Plant`` (zero-order hold over
the control period Ts, saturation at the drive limits, ``measure()`` with the drive encoders
and the platform position y by forward kinematics, the true state for metrics), for any model
that follows ``sliding_star.model.mjcf_model``'s naming contract: nu drives (forces [N] or torques
[N m]) and k platform coordinates (x, z [m] and phi [rad] if the platform turns).

The plant starts from joint coordinates (``GenericModel.joint_coordinates`` of y0 with the
plant's own model, qvel = R y0'), so a perturbed plant starts with its loops closed. The sensor's
forward kinematics runs with a ``GenericModel`` (the plant's own, or a controller's nominal one),
warm-started from its last solution. The loop closure (the largest distance between connected
points) is measured at every physics step.

Effects (``PlantEffects``): encoder resolution, noise and delay, drive faults (any drive 1..nu,
by schedule or by ``fail_drive``), payload changes, and LuGre friction on prismatic drives
(one value per parameter for all drives, ``LuGreFriction``); Dahl hysteresis is modelled on
Sliding Star's three carriages only, and it and LuGre on rotary drives are refused in one line.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from sliding_star.plant.effects import PlantEffects, Sensor
from sliding_star.errors import NumericalError, ParameterError
from sliding_star.plant.friction import LuGreFriction
from sliding_star.model.mjcf_model import GenericModel
from sliding_star.plant.plant import DriveEvents, Measurement, drive_constants, substeps



class GenericPlant(DriveEvents):
    """MuJoCo simulation of a closed-loop robot with zero-order-hold drives and sensors.

    Parameters
    ----------
    model : mujoco.MjModel
        The compiled plant model (possibly perturbed), ``GenericModel``'s naming contract.
    ts : float
        Control period [s]; a whole multiple of ``model.opt.timestep``.
    sensor_model : GenericModel, optional
        Model of the sensor's forward kinematics (default: the plant's own, ``true_model``).
    effects : PlantEffects, optional
        Sensors, faults and payload changes (default: none).

    Raises
    ------
    ParameterError
        Effects this plant does not model (hysteresis, LuGre friction, motor encoders), a
        sensor model with other drives or outputs, a Ts that is not a multiple of dt.
    """

    def __init__(self, model: mujoco.MjModel, ts: float = 0.002, sensor_model: GenericModel | None = None,
                 effects: PlantEffects | None = None) -> None:
        self.effects = effects if effects is not None else PlantEffects()
        if not isinstance(self.effects, PlantEffects):
            raise ParameterError(f"effects must be a PlantEffects, got {type(self.effects).__name__}")
        if self.effects.payload_changes:
            model = copy.copy(model)  # payload changes edit body_mass: never touch the caller's model
        self.model = model
        self.data = mujoco.MjData(model)
        #: The plant's own model in independent coordinates (its true geometry, for metrics).
        self.true_model = GenericModel(model, f"{_name(model)} plant")
        self._refuse_effects()
        self.sensor_model = sensor_model if sensor_model is not None else self.true_model
        tm, sm = self.true_model, self.sensor_model
        if (sm.n_drives, sm.n_outputs) != (tm.n_drives, tm.n_outputs):
            raise ParameterError(f"sensor model '{sm.name}' has {sm.n_drives} drives and {sm.n_outputs} outputs, "
                                 f"the plant {tm.n_drives} and {tm.n_outputs}")
        self.ts = float(ts)
        self.dt = float(model.opt.timestep)
        self.n_sub = substeps(self.ts, self.dt)
        self.n_drives, self.n_outputs = tm.n_drives, tm.n_outputs
        self.output_names, self.drive_units = tm.output_names, tm.drive_units
        self.force_limit = tm.force_limit.copy()
        #: Drive current per unit input [A/N or A/(N m)]: 1 / k_F of a prismatic drive, 1 / k_T of
        #: a rotary one (``sliding_star.plant.plant.drive_constants``).
        self.current_constant = 1.0 / drive_constants(self.true_model.drive_units)
        #: qpos (= qvel) addresses of the drive joints and of the platform coordinates.
        self.drive_index, self.platform_index = tm.drive_index.copy(), tm.platform_index.copy()
        #: Platform position minus its joints' qpos (zero: the joints are the coordinates).
        self.platform_offset = np.zeros(self.n_outputs)
        self._limit = [float(v) for v in self.force_limit]
        self._drive_dof = model.jnt_dofadr[model.actuator_trnid[:, 0]].copy()
        pairs = _connected_pairs(model)
        #: Flat indices into site_xpos of the connected points, (a x, a y, a z, b x, b y, b z) per loop.
        self._pair_flat = np.array([3 * site + i for a, b in pairs for site in (a, b) for i in range(3)], dtype=int)
        self._site_xpos = self.data.site_xpos
        self._platform_body = model.body("platform").id
        self._platform_mass = float(model.body_mass[self._platform_body])
        self._payload0 = self.effects.initial_payload
        self._bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        self.effects.lugre.check_step(self.dt)
        self.reset()

    def _refuse_effects(self) -> None:
        fx, name = self.effects, _name(self.model)
        if fx.hysteresis.enabled:
            raise ParameterError(f"robot '{name}': drive hysteresis is modelled on Sliding Star's carriages only")
        hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
        if fx.lugre.enabled and any(int(self.model.jnt_type[j]) == hinge for j in self.model.actuator_trnid[:, 0]):
            raise ParameterError(f"robot '{name}': LuGre friction is modelled on prismatic drives (carriages) only")
        if fx.sensors.encoder != "carriage":
            raise ParameterError(f"robot '{name}': motor encoders need backlash motors (Sliding Star only)")
        for f in fx.faults:
            if f.drive > self.true_model.n_drives:
                raise ParameterError(f"robot '{name}': faulty drive must be 1..{self.true_model.n_drives}, "
                                     f"got {f.drive}")

    # --------------------------------------------------------------------------------- state
    def reset(self, y0: np.ndarray | None = None, yd0: np.ndarray | None = None) -> None:
        """Put the platform at y0 (k,) [m, rad] with velocity yd0 (k,), loops closed exactly (the
        plant's own model; default: home at rest)."""
        k = self.n_outputs
        y0 = np.zeros(k) if y0 is None else np.asarray(y0, dtype=float)
        yd0 = np.zeros(k) if yd0 is None else np.asarray(yd0, dtype=float)
        if yd0.shape != (k,) or not np.all(np.isfinite(yd0)):
            raise ParameterError(f"initial platform velocity must be {k} finite numbers, got {yd0!r}")
        mujoco.mj_resetData(self.model, self.data)
        self.true_model.check_workspace(y0, "initial platform position")
        s = self.true_model.joint_coordinates(y0)
        self.data.qpos[:] = s
        self.data.qvel[:] = self.true_model.null_space_at(s) @ yd0  # s' = R y'
        mujoco.mj_forward(self.model, self.data)
        self.max_loop_violation = self.loop_violation()
        self.step_loop_violation = self.max_loop_violation
        self.last_u = np.zeros(self.n_drives)
        fx = self.effects
        self._schedule_events(fx)
        self._sensor = None if fx.sensors.ideal else Sensor(fx.sensors, fx.rng())
        self._lugre = LuGreFriction(fx.lugre, self.dt, self.n_drives) if fx.lugre.enabled else None
        self._sensor_guess = self.sensor_model.joint_coordinates(y0)  # warm start of the sensor's kinematics

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    def loop_violation(self) -> float:
        """Largest distance between connected points [m] at the current kinematics (on floats:
        it runs at every physics step)."""
        xpos, worst = self._site_xpos.take(self._pair_flat).tolist(), 0.0
        for i in range(0, len(xpos), 6):
            ax, ay, az, bx, by, bz = xpos[i:i + 6]
            dx, dy, dz = ax - bx, ay - by, az - bz
            worst = max(worst, dx * dx + dy * dy + dz * dz)
        return math.sqrt(worst)

    def platform_position(self) -> np.ndarray:
        """True platform coordinates (k,) [m, rad] (for metrics, not control)."""
        return self.data.qpos[self.platform_index]

    def platform_velocity(self) -> np.ndarray:
        """True platform velocity (k,) [m/s, rad/s] (for metrics, not control)."""
        return self.data.qvel[self.platform_index]

    def encoder_positions(self) -> np.ndarray:
        """What ideal encoders read (nu,) [m or rad]: the drive joints."""
        return self.data.qpos[self.drive_index]

    def measure(self) -> Measurement:
        """Sensor readings now: drive encoders (resolution, noise and delay if configured) and
        the platform by forward kinematics of the encoders with the sensor model (``t`` is the
        time the readings were taken)."""
        q, t = self.encoder_positions(), float(self.data.time)
        if self._sensor is not None:
            t, q = self._sensor.read(t, q)
        s = self.sensor_model.forward_configuration(q, self._sensor_guess)
        self._sensor_guess = s
        return Measurement(t=t, q=q, y=s[self.platform_index])

    # ---------------------------------------------------------------------------------- step
    def saturate(self, u: np.ndarray) -> np.ndarray:
        """Clip drive inputs u (nu,) to the limits [-limit, limit] (on floats)."""
        return np.array([min(max(v, -lim), lim) for v, lim in zip(np.asarray(u, dtype=float).tolist(), self._limit)])

    def step(self, u: np.ndarray) -> np.ndarray:
        """Hold drive inputs u (nu,) [N or N m] over one control period Ts; return those applied
        (after saturation and faults).

        Raises
        ------
        NumericalError
            If u is not nu finite numbers or the physics becomes unstable.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n_drives,) or not np.isfinite(u).all():
            raise NumericalError(f"drive inputs must be {self.n_drives} finite numbers, got {u!r} "
                                 f"at t = {self.time:.4f} s")
        applied = self.saturate(u)
        if self.failed:
            applied = applied * self._working + self._stuck
        m, d = self.model, self.data
        d.ctrl[:] = applied
        worst = 0.0
        step, kinematics, violation = mujoco.mj_step, mujoco.mj_kinematics, self.loop_violation
        lugre, dof = self._lugre, self._drive_dof
        for _ in range(self.n_sub):
            if lugre is not None:  # LuGre friction on each drive, updated every physics step
                d.qfrc_applied[dof] = lugre.update(d.qvel[dof].tolist())
            step(m, d)
            kinematics(m, d)  # the kinematics at the new state: every physics step's loop closure
            v = violation()
            if v > worst:
                worst = v
        if d.warning[self._bad_qacc].number > 0 or not math.isfinite(float(d.qpos.sum())):
            raise NumericalError(f"the physics became unstable at t = {self.time:.4f} s")
        self.step_loop_violation = worst
        self.max_loop_violation = max(self.max_loop_violation, worst)
        self.last_u = applied
        return applied

    def set_platform_force(self, force: np.ndarray) -> None:
        """Apply an external force at the platform, held until changed: (fx, fz) [N], and with a
        turning platform optionally a torque [N m] about its hinge axis -y (counter-clockwise)."""
        f = np.asarray(force, dtype=float)
        if f.shape not in ((2,), (self.n_outputs,)) or not np.all(np.isfinite(f)):
            raise ParameterError(f"platform force must be 2 or {self.n_outputs} finite numbers, got {force!r}")
        wrench = self.data.xfrc_applied[self._platform_body]
        wrench[:] = 0.0
        wrench[[0, 2]] = f[:2]
        if f.size == 3:
            wrench[4] = -f[2]  # torque along -y

    def current(self, u: np.ndarray) -> np.ndarray:
        """Drive currents [A] of drive inputs u (nu,) [N or N m]: u / k_F or u / k_T."""
        return np.asarray(u) * self.current_constant


def _name(model: mujoco.MjModel) -> str:
    return model.names[: model.names.index(b"\0")].decode() or "MJCF"


def _connected_pairs(model: mujoco.MjModel) -> list[tuple[int, int]]:
    """Site ids of the two points of every active ``<connect>`` loop (sites, as the family names
    them: ``ParameterError`` otherwise)."""
    pairs = []
    for e in range(model.neq):
        if not model.eq_active0[e]:
            continue
        if int(model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_CONNECT) or \
                int(model.eq_objtype[e]) != int(mujoco.mjtObj.mjOBJ_SITE):
            raise ParameterError(f"{_name(model)}: the plant measures loops closed by <connect> equalities "
                                 "between sites only")
        pairs.append((int(model.eq_obj1id[e]), int(model.eq_obj2id[e])))
    return pairs
