"""Plant-side effects that are not edits of the MJCF: drive-friction hysteresis, sensor
imperfections, drive faults and a payload that changes during a run.

Everything here is off by default (``PlantEffects()`` is the ideal plant) and deterministic: the
measurement noise comes from a ``numpy.random.Generator`` seeded by the caller (the scenario
seed), so the same scenario and seed give bit-identical runs. Guide friction (viscous, Coulomb),
backlash, masses and arm lengths are model edits: see ``sliding_star.builders.sliding_star_mjcf.Perturbation``
and ``sliding_star.builders.robot_perturbation.RobotPerturbation``. Every effect applies to any
robot, in its drives' units (N and m on a prismatic drive, N m and rad on a rotary one); a
per-drive value is one number (every drive alike) or one per drive (``PlantEffects.check_drives``).

Drive-friction hysteresis is the Dahl model (presliding friction with memory of the motion's
direction): per drive, with displacement x along the guide (or the angle of a rotary drive),

    dF/dx = sigma (1 - F / F_c sgn(x')),     integrated exactly over each physics step:
    F(x + dx) = s F_c + (F - s F_c) exp(-sigma |dx| / F_c),   s = sgn(dx)

F opposes the motion, is bounded by F_c and, for small reversals, follows the stiff presliding
branch of slope sigma: plotted against x it draws the hysteresis loops that cause the
steady-state errors of section 3.1 of the paper.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sliding_star.errors import NumericalError, ParameterError
from sliding_star.plant.friction import LuGreConfig, broadcast, per_drive

FAULT_KINDS = ("zero", "stuck")
#: Finest encoder resolution accepted [m] (1 nm; 0 means exact readings).
MIN_RESOLUTION = 1e-9
#: exp(-x) is 0 to double rounding for x beyond this (exp(-746) underflows to 0).
_EXP_ZERO = 746.0
ENCODER_SITES = ("carriage", "motor")


def _number(name: str, value, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParameterError(f"{name} must be a number in [{lo:g}, {hi:g}], got {value!r}")
    v = float(value)
    if not (np.isfinite(v) and lo <= v <= hi):
        raise ParameterError(f"{name} must be a number in [{lo:g}, {hi:g}], got {value!r}")
    return v


@dataclass(frozen=True)
class HysteresisConfig:
    """Dahl friction of the drives (off when every ``level`` is 0).

    Attributes
    ----------
    level : tuple of float
        Friction force F_c reached in steady sliding [N or N m], in [0, 50]: one value (every
        drive) or one per drive.
    stiffness : float
        Presliding stiffness sigma [N/m or N m/rad], in [1e3, 1e8] (the slope right after a reversal).
    """

    level: tuple[float, ...] = (0.0,)
    stiffness: float = 1e6

    def __post_init__(self) -> None:
        object.__setattr__(self, "level", per_drive("hysteresis level", self.level, 0.0, 50.0))
        object.__setattr__(self, "stiffness", _number("hysteresis stiffness", self.stiffness, 1e3, 1e8))

    @property
    def enabled(self) -> bool:
        return any(v > 0 for v in self.level)


class DahlFriction:
    """State of the Dahl friction of the drives (module docstring).

    Parameters
    ----------
    config : HysteresisConfig
    drives : int, optional
        Number of drives (default: the number of levels); one level applies to every drive.
    robot : str
        The robot's name, for messages.
    """

    def __init__(self, config: HysteresisConfig, drives: int | None = None, robot: str = "") -> None:
        self.config = config
        n = len(config.level) if drives is None else int(drives)
        self._fc = np.asarray(broadcast(config.level, n, "hysteresis level", robot), dtype=float)
        self._active = self._fc > 0
        self._fc_safe = np.where(self._active, self._fc, 1.0)  # F_c, 1 where inactive (no 0/0)
        self._sigma = float(config.stiffness)
        self.force = np.zeros(n)
        self._x: np.ndarray | None = None

    def reset(self, x: np.ndarray) -> None:
        """Start at rest at drive positions x (nu,) [m or rad] with no friction force."""
        self.force = np.zeros(self._fc.size)
        self._x = np.array(x, dtype=float)

    def update(self, x: np.ndarray) -> np.ndarray:
        """Move to drive positions x (nu,) [m or rad]; return the friction forces (nu,) [N or N m]
        (opposing the motion, along each guide or about each axis), exact for the displacement
        since the last call.

        Raises
        ------
        NumericalError
            If a drive position is not finite (the physics has failed).
        """
        x = np.asarray(x, dtype=float)
        if not math.isfinite(float(x.sum())):
            raise NumericalError(f"Dahl friction: drive positions must be finite, got {x!r}")
        if self._x is None:
            self.reset(x)
        dx = x - self._x
        self._x = x.copy()
        moving = self._active & (dx != 0)
        if not moving.any():
            return self.force
        target = -np.sign(dx) * self._fc  # friction opposes the motion: F -> -F_c sgn(x')
        # decay exp(-sigma |dx| / F_c); where sigma |dx| >= 746 F_c it is 0 to rounding, which is
        # also what a tiny F_c gives (there the quotient alone would overflow)
        arg = self._sigma * np.abs(dx)
        finite = moving & (arg < _EXP_ZERO * self._fc)
        decay = np.exp(-np.where(finite, arg, 0.0) / self._fc_safe) * finite
        self.force = np.where(moving, target + (self.force - target) * decay, self.force)
        return self.force


@dataclass(frozen=True)
class SensorConfig:
    """Imperfections of the drive encoders (all off by default).

    Attributes
    ----------
    resolution : float
        Encoder resolution (quantization step) [m or rad]: 0 (exact) or in [1e-9, 1e-3] (finer
        steps mean nothing physical; near the float limit the division by the step overflows).
    noise : float
        Standard deviation of white Gaussian noise on each encoder reading [m or rad], in [0, 1e-3].
    delay : int
        Measurement delay in whole samples, in [0, 20]: the controller at step k sees the
        encoders of step k - delay (the first reading repeated before that).
    encoder : {"carriage", "motor"}
        Where the encoders sit when a drive has backlash: on the carriage or driven link (a
        linear scale or a joint encoder: the gap inside the loop) or on the motor (the gap
        outside the loop).
    """

    resolution: float = 0.0
    noise: float = 0.0
    delay: int = 0
    encoder: str = "carriage"

    def __post_init__(self) -> None:
        object.__setattr__(self, "resolution", _number("encoder resolution", self.resolution, 0.0, 1e-3))
        if 0.0 < self.resolution < MIN_RESOLUTION:
            raise ParameterError(f"encoder resolution must be 0 (exact) or in [{MIN_RESOLUTION:g}, 0.001] m, "
                                 f"got {self.resolution!r}")
        object.__setattr__(self, "noise", _number("encoder noise", self.noise, 0.0, 1e-3))
        if isinstance(self.delay, bool) or not isinstance(self.delay, (int, np.integer)) or not 0 <= self.delay <= 20:
            raise ParameterError(f"measurement delay must be a whole number of samples in [0, 20], got {self.delay!r}")
        if self.encoder not in ENCODER_SITES:
            raise ParameterError(f"encoder must be one of {ENCODER_SITES}, got {self.encoder!r}")

    @property
    def ideal(self) -> bool:
        return self.resolution == 0.0 and self.noise == 0.0 and self.delay == 0


class Sensor:
    """Turns true encoder positions into readings: noise, quantization, then delay.

    Parameters
    ----------
    config : SensorConfig
    rng : numpy.random.Generator
        Source of the noise (seeded by the caller).
    """

    def __init__(self, config: SensorConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        self._buffer: deque[tuple[float, np.ndarray]] = deque(maxlen=config.delay + 1)

    def reset(self) -> None:
        self._buffer.clear()

    def read(self, t: float, q: np.ndarray) -> tuple[float, np.ndarray]:
        """The reading (time it was taken [s], encoder values (nu,) [m or rad]) seen at time t.

        Raises
        ------
        NumericalError
            If a true encoder position is not finite.
        """
        c = self.config
        q = np.array(q, dtype=float)
        if q.ndim != 1 or not math.isfinite(float(q.sum())):
            raise NumericalError(f"sensor: encoder positions must be finite numbers (one per drive), got {q!r}")
        if c.noise > 0.0:
            q = q + self.rng.normal(0.0, c.noise, q.size)
        if c.resolution > 0.0:
            q = c.resolution * np.round(q / c.resolution)
        self._buffer.append((t, q))
        return self._buffer[0]


@dataclass(frozen=True)
class DriveFault:
    """One drive fails at a given time.

    Attributes
    ----------
    drive : int
        Drive number, >= 1 (the plant refuses a number beyond its drives, 1..nu).
    time : float
        Time of the fault [s], >= 0.
    kind : {"zero", "stuck"}
        ``"zero"``: its force (torque) drops to zero (amplifier off, the drive runs free);
        ``"stuck"``: its force stays at the value it had at the fault (a frozen amplifier).
    """

    drive: int
    time: float
    kind: str = "zero"

    def __post_init__(self) -> None:
        if isinstance(self.drive, bool) or not isinstance(self.drive, (int, np.integer)) or self.drive < 1:
            raise ParameterError(f"faulty drive must be a drive number >= 1, got {self.drive!r}")
        object.__setattr__(self, "time", _number("fault time", self.time, 0.0, np.inf))
        if self.kind not in FAULT_KINDS:
            raise ParameterError(f"fault kind must be one of {FAULT_KINDS}, got {self.kind!r}")


@dataclass(frozen=True)
class PayloadChange:
    """The payload at the platform becomes ``payload`` [kg] (>= 0) at ``time`` [s]."""

    time: float
    payload: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", _number("payload change time", self.time, 0.0, np.inf))
        object.__setattr__(self, "payload", _number("payload", self.payload, 0.0, 5.0))


@dataclass(frozen=True)
class PlantEffects:
    """Everything the plant does beyond the (perturbed) MJCF physics. Default: nothing.

    Attributes
    ----------
    hysteresis : HysteresisConfig
    lugre : LuGreConfig
        LuGre friction of the drives (stiction, presliding; ``sliding_star.plant.friction``).
    sensors : SensorConfig
    faults : tuple of DriveFault
    payload_changes : tuple of PayloadChange
    seed : int
        Seed of the measurement noise (>= 0).
    initial_payload : float
        The payload already compiled into the plant model (``Perturbation.payload``) [kg]; a
        payload change replaces it.
    """

    hysteresis: HysteresisConfig = field(default_factory=HysteresisConfig)
    lugre: LuGreConfig = field(default_factory=LuGreConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    faults: tuple[DriveFault, ...] = ()
    payload_changes: tuple[PayloadChange, ...] = ()
    seed: int = 0
    initial_payload: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "initial_payload", _number("initial payload", self.initial_payload, 0.0, 5.0))
        object.__setattr__(self, "faults", tuple(self.faults))
        object.__setattr__(self, "payload_changes", tuple(self.payload_changes))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError(f"seed must be a whole number >= 0, got {self.seed!r}")
        drives = [f.drive for f in self.faults]
        if len(set(drives)) != len(drives):
            raise ParameterError(f"each drive can fail only once, got faults on drives {drives}")
        if len(self.faults) > 1:
            raise ParameterError("at most one drive may fail (two remaining drives are needed for the 2-DOF platform)")

    def check_drives(self, drives: int, robot: str = "") -> None:
        """Refuse per-drive values that are neither one value nor one per drive, and a faulty
        drive beyond the robot's ``drives``.

        Raises
        ------
        ParameterError
            One line naming the value, the robot and its number of drives.
        """
        broadcast(self.hysteresis.level, drives, "hysteresis level", robot)
        self.lugre.for_drives(drives, robot)
        who = f"robot {robot!r}" if robot else "the plant"
        for f in self.faults:
            if f.drive > drives:
                span = "1, 2 or 3" if drives == 3 else f"1..{drives}"
                raise ParameterError(f"faulty drive must be {span} ({who} has {drives} drives), got {f.drive}")

    def rng(self) -> np.random.Generator:
        """A fresh noise generator from the seed (each run starts the same sequence)."""
        return np.random.default_rng(self.seed)
