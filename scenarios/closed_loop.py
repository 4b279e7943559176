"""The closed loop: one controller on one plant, step by step, as the runner runs it.

``close_loop(plant, controller, reference, steps, options)`` runs k = 0 ... K-1:

1. the platform disturbance switches on or off when due, and the plant's faults and payload
   changes due now are applied; a fault-aware controller (and the observer) is told of a fault;
2. the window w(k+1 ... k+N) is cut from the reference columns (views where it lies inside
   them, the last sample held past their end);
3. y(k) is measured, u(k) = ``control(k, y(k), w)`` asked for and timed, the controller's
   ``diagnostics()`` logged;
4. the observer, if any, sees (k, measurement, window, u(k)) (a second controller on the same
   measurements, a probe of the plant's state);
5. the plant steps with u(k), and the run stops if the tracking error |w(k) - y(k)| of the
   platform's coordinates in metres exceeds the abort error.

The body of a step is ``LoopStepper``'s: ``begin`` (1-2), ``measure`` (y(k) of 3), then, with
u(k) from whatever computes it, ``advance`` (4-5 and the log); ``close_loop`` drives it with a
controller, and anything else that closes the loop one step at a time (a learning environment,
``scenarios.gym_env``) drives the same stepper, so that both run the same steps.

Per step only what changes is logged (``LoopLog``); everything else (times, true positions,
internal force) is derived from the log afterwards. A failure of the sensors or the controller
(any exception, ``sys.exit`` too), drive forces of the wrong shape or not finite, and a
divergence stop the run: the log keeps the steps done and says why (``LoopLog.status``). At
k = 0 a numerical or workspace error is raised instead (nothing ran: the set-up is wrong).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from sliding_star.controllers.api import ReferenceWindow, notify_fault
from sliding_star.errors import NumericalError, ParameterError, WorkspaceError
from sliding_star.scenarios import robot as robot_mod

__all__ = ["Disturbance", "LoopLog", "LoopOptions", "LoopStepper", "close_loop"]

Progress = Callable[[str, int, int], None]
#: ``observer(k, measurement, window, u)``, called before the plant steps with u(k).
Observer = Callable[[int, Any, ReferenceWindow, np.ndarray], None]
_DIAGNOSTIC_NAME = re.compile(r"[A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class Disturbance:
    """A force pulse at the platform.

    Attributes
    ----------
    force : sequence of float
        The force [N] in x, z (``Plant.set_platform_force``), kept as given (the event text
        shows it so).
    start, stop : int
        The steps at which it switches on and off, start < stop (stop = start: it switches on
        and stays on).
    """

    force: Sequence[float]
    start: int
    stop: int


@dataclass(frozen=True)
class LoopOptions:
    """How ``close_loop`` runs and what it logs.

    Attributes
    ----------
    label : str
        The controller's name in the status and the events.
    abort_error : float
        The run stops when |w(k) - y(k)| over the platform coordinates in metres exceeds this
        [m], > 0 (default inf: never).
    disturbance : Disturbance, optional
        A platform force pulse.
    events : bool
        Apply the plant's faults and payload changes when due and tell a fault-aware controller
        (default True).
    corridor : (lower, upper), optional
        Corridor bounds (n, k) [m] beside the reference rows, cut into every window.
    checked : bool
        Mark the windows checked (every reference sample finite and inside the nominal
        workspace, checked by the caller), so that a controller may skip its own check.
    observer : callable, optional
        ``observer(k, measurement, window, u)`` after the controller, before the plant steps;
        if it has a ``notify_fault(drive, kind)`` method it is told of faults as the
        controller is. Its exceptions propagate.
    log : bool
        Keep every step's row (default True); False keeps only the last step's (a long run's
        log is large: 10 minutes at 2 ms are 300 000 rows).
    diagnostics : bool
        Call the controller's ``diagnostics()`` (if it has one) after every ``control`` and log
        its named scalars (default True).
    progress : callable, optional
        ``progress(label, steps done, steps)`` every 50 steps and at the last.
    outputs, units : tuple of str, optional
        The platform coordinates' names and units (default: the plant's own model's), named in
        the abort message.
    """

    label: str = "controller"
    abort_error: float = math.inf
    disturbance: Disturbance | None = None
    events: bool = True
    corridor: tuple[np.ndarray, np.ndarray] | None = None
    checked: bool = False
    observer: Observer | None = None
    log: bool = True
    diagnostics: bool = True
    progress: Progress | None = None
    outputs: tuple[str, ...] | None = None
    units: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        a = self.abort_error
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not a > 0.0:
            raise ParameterError(f"LoopOptions.abort_error must be a number of metres > 0 (inf: never), got {a!r}")


@dataclass
class LoopLog:
    """What a closed loop logs per step k, and how it ended.

    Attributes
    ----------
    qpos : ndarray, shape (K, nq)
        The plant's whole qpos row at k, before the step (true platform and drive positions).
    measured : ndarray, shape (K, k)
        Measured platform position y(k) [m, rad].
    command, force : ndarray, shape (K, nu)
        Commanded and applied drive inputs [N or N m].
    violation : ndarray, shape (K,)
        Loop-closure violation over the step [m].
    controller_time : ndarray, shape (K,)
        Wall-clock time of ``control`` [s].
    diagnostics : dict of str to ndarray, shape (K,)
        The controller's named diagnostics, NaN where not reported.
    done : int
        Steps logged (fewer than asked if the run stopped). After ``close_loop`` the arrays
        hold exactly these rows (one row, the last, without ``LoopOptions.log``).
    status : str
        ``"ok"``, ``"stopped: ..."`` (a numerical or workspace error, a divergence) or
        ``"failed: ..."`` (any other exception of the sensors or the controller).
    events : list of (float, str)
        Time [s] and text of the disturbance, faults, payload changes and the stop.
    """

    qpos: np.ndarray
    measured: np.ndarray
    command: np.ndarray
    force: np.ndarray
    violation: np.ndarray
    controller_time: np.ndarray
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    done: int = 0
    status: str = "ok"
    events: list = field(default_factory=list)

    @classmethod
    def zeros(cls, steps: int, nq: int, n_outputs: int = 2, n_drives: int = 3) -> "LoopLog":
        """Room for ``steps`` steps of a plant with ``nq`` position coordinates, k platform
        coordinates and nu drives."""
        return cls(np.zeros((steps, nq)), np.zeros((steps, n_outputs)), np.zeros((steps, n_drives)),
                   np.zeros((steps, n_drives)), np.zeros(steps), np.zeros(steps))

    def diagnose(self, k: int, values: Any, label: str) -> None:
        """Log the controller's ``diagnostics()`` of row k (a dict of named finite scalars)."""
        if not isinstance(values, dict):
            raise NumericalError(f"controller {label!r}: diagnostics() must return a dict of named numbers, "
                                 f"got {type(values).__name__}")
        for name, value in values.items():
            series = self.diagnostics.get(name)
            if series is None and not (isinstance(name, str) and _DIAGNOSTIC_NAME.fullmatch(name)):
                raise NumericalError(f"controller {label!r}: diagnostic name {name!r} must be letters, digits, "
                                     "'_', '-' or '.'")
            if series is None:
                series = self.diagnostics[name] = np.full(self.controller_time.shape[0], np.nan)
            try:
                series[k] = value
            except (TypeError, ValueError):
                raise NumericalError(f"controller {label!r}: diagnostic {name!r} must be a number, "
                                     f"got {value!r}") from None

    def _end(self, done: int, status: str, events: list, keep: bool) -> "LoopLog":
        """Record how the loop ended; with every row kept, cut the arrays to the rows logged."""
        self.done, self.status, self.events = done, status, events
        if keep:
            self.qpos, self.measured, self.command = self.qpos[:done], self.measured[:done], self.command[:done]
            self.force, self.violation = self.force[:done], self.violation[:done]
            self.controller_time = self.controller_time[:done]
            self.diagnostics = {name: values[:done] for name, values in self.diagnostics.items()}
        return self


def _apply_plant_events(plant: Any, ctrl: object, observer: object, label: str, t: float, events: list) -> float:
    """Apply the faults and payload changes due now, tell a fault-aware controller (and
    observer) of a fault, log them in ``events``; return the time of the next event [s]."""
    for ev in plant.apply_events():
        events.append((t, ev.text))
        if ev.kind == "fault":
            if notify_fault(ctrl, ev.drive, ev.fault):
                events.append((t, f"controller {label!r} notified of the fault of drive{ev.drive}"))
            if observer is not None:
                notify_fault(observer, ev.drive, ev.fault)
    return plant.next_event_time()


def _read_only_views(columns: Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
    """Views of the reference columns (n, k) that cannot be written into (windows are views: a
    controller must not write into them)."""
    views = tuple(np.asarray(a, dtype=float).view() for a in columns)
    for a in views:
        a.flags.writeable = False
    return views


def _diagnostics_method(ctrl: object) -> Callable[[], dict] | None:
    """The controller's ``diagnostics`` method, or None if it has none."""
    method = getattr(ctrl, "diagnostics", None)
    return method if callable(method) else None


class _NotDriveForces(TypeError):
    """What a controller's ``control`` returned is not an array of numbers."""


def _drive_forces(u: Any, label: str) -> np.ndarray:
    """``u`` as a float array; raise :class:`_NotDriveForces` if it is not numbers (strings, None)."""
    try:
        return np.asarray(u, dtype=float)
    except (TypeError, ValueError) as exc:
        reason = (str(exc).splitlines() or [""])[0]
        raise _NotDriveForces(f"controller {label!r} returned a {type(u).__name__} that is not drive forces "
                              f"({reason})") from None


def _stop_status(exc: BaseException, label: str, t: float) -> str:
    """The one-line status of a run stopped by ``exc`` at time t [s]: ``"stopped: ..."`` for the
    project's numerical and workspace errors, ``"failed: ... raised TYPE ..."`` for any other."""
    if isinstance(exc, (NumericalError, WorkspaceError)):
        return f"stopped: controller {label!r} at t = {t:.3f} s: {exc}"
    if isinstance(exc, _NotDriveForces):
        return f"failed: {exc} at t = {t:.3f} s"
    reason = (str(exc).strip().splitlines() or [""])[0]
    return f"failed: controller {label!r} raised {type(exc).__name__} at t = {t:.3f} s: {reason}"


@dataclass(frozen=True)
class _Platform:
    """Where the plant's qpos holds the platform coordinates, their names and units, and which
    of them the abort error measures (those in metres)."""

    address: np.ndarray  # (k,) qpos addresses
    offset: np.ndarray  # (k,) y = qpos[address] + offset
    names: tuple[str, ...]
    units: tuple[str, ...]
    metre: tuple[int, ...]  # indices of the coordinates in m

    @classmethod
    def of(cls, plant: Any, options: LoopOptions, n_columns: int) -> "_Platform":
        address, offset, _ = robot_mod.platform_coordinates(plant)
        model = None if options.outputs is not None and options.units is not None else plant.true_model
        names = tuple(options.outputs if options.outputs is not None else model.output_names)
        units = tuple(options.units if options.units is not None else model.output_units)
        if not len(names) == len(units) == address.size == n_columns:
            raise ParameterError(f"the reference has {n_columns} columns, the plant's platform coordinates are "
                                 f"({', '.join(names)}) in ({', '.join(units)}) at {address.size} joints")
        metre = tuple(i for i, unit in enumerate(units) if unit == "m")
        if not metre and math.isfinite(options.abort_error):
            raise ParameterError(f"abort_error is in metres, but no platform coordinate ({', '.join(names)}) is "
                                 f"in m ({', '.join(units)})")
        return cls(np.asarray(address), np.asarray(offset, dtype=float), names, units, metre)

    def divergence(self, label: str, err: float, abort: float, t: float, row: np.ndarray, ref: np.ndarray) -> str:
        """The message of a run stopped at time t [s] by the tracking error ``err`` [m], with each
        coordinate's error w - y of the qpos row at that step."""
        error = ref - (row[self.address] + self.offset)
        shown = ", ".join(f"{name} {_scaled(e, unit)}" for name, e, unit in zip(self.names, error, self.units))
        counted = ", ".join(self.names[i] for i in self.metre)
        return (f"controller {label!r} diverged: tracking error |w - y| of ({counted}) {err * 1e3:.1f} mm > "
                f"abort_error {abort * 1e3:.1f} mm at t = {t:.3f} s; errors {shown}")


def _scaled(value: float, unit: str) -> str:
    """A coordinate's error for a message: metres in mm, radians in mrad, any other unit as it is."""
    if unit in ("m", "rad"):
        return f"{value * 1e3:.3g} m{unit}"
    return f"{value:.4g} {unit}"


def _window(pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, corridor: tuple[np.ndarray, ...] | None, k: int,
            horizon: int, checked: bool) -> ReferenceWindow:
    """w(k+1 ... k+N) with a corridor's bounds, or past the end of the reference (the last sample
    held); views where the window lies inside the columns."""
    last = pos.shape[0] - 1
    rows: slice | np.ndarray = slice(k + 1, k + 1 + horizon)
    if k + horizon > last:
        rows = np.minimum(np.arange(k + 1, k + 1 + horizon), last)
    lower, upper = (None, None) if corridor is None else (corridor[0][rows], corridor[1][rows])
    return ReferenceWindow(pos[rows], vel[rows], acc[rows], lower, upper, checked=checked)


def _check(reference: Sequence[np.ndarray], steps: int) -> None:
    """Check the reference and the number of steps (one-line errors)."""
    if len(reference) != 3:
        raise ParameterError(f"the reference must be (position, velocity, acceleration), got {len(reference)} arrays")
    shapes = {np.shape(a) for a in reference}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2 or min(next(iter(shapes))) < 1:
        raise ParameterError(f"the reference columns must be three arrays of one shape (n, k), n, k >= 1, got shapes "
                             f"{[np.shape(a) for a in reference]}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
        raise ParameterError(f"steps must be a whole number >= 0, got {steps!r}")


def _horizon(horizon: Any) -> int:
    """A controller's horizon N as an int, after checking it (one-line error)."""
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ParameterError(f"the controller's horizon must be an integer >= 1, got {horizon!r}")
    return int(horizon)


class LoopStepper:
    """The closed loop's per-step body, one step at a time: what ``close_loop`` drives, and
    what drives anything else that closes the loop step by step (a learning environment).

    Step k is::

        window = stepper.begin()          # disturbance, plant events due at k; w(k+1 ... k+N)
        meas = stepper.measure()          # y(k)
        u = ...                           # the drive inputs u(k) (nu,), from meas and window
        going = stepper.advance(u)        # log, checks, observer, plant step, abort check

    until ``advance`` returns False (the run stopped: ``status`` says why) or ``k`` reaches
    ``steps``; then ``finish()`` is the log. A failure of the sensors or of what computed u(k)
    is recorded with ``stop(exc)``.

    Parameters
    ----------
    plant : Plant
        Reset at its initial state (``reset``).
    reference : (position, velocity, acceleration)
        The reference in the controllers' window columns, each (n, k) [m, rad, per s, per s^2]
        (as ``close_loop``).
    steps : int
        Steps K of the run, >= 0.
    options : LoopOptions
        Abort error, disturbance, events, corridor, observer, logging.
    horizon : int
        Rows N of every window, >= 1.
    controller : object, optional
        Told of drive faults (``notify_fault``) when they happen.

    Attributes
    ----------
    k : int
        The step the next ``begin`` starts (steps done so far).
    log : LoopLog
        The rows logged (all of them, or only the last without ``LoopOptions.log``).
    status : str
        ``"ok"`` while the run goes on, else why it stopped (``LoopLog.status``).
    events : list of (float, str)
        Time [s] and text of the disturbance, faults, payload changes and the stop, so far.
    window : ReferenceWindow
        The window of the step begun.
    measurement : Measurement
        The measurement of the step begun.
    """

    def __init__(self, plant: Any, reference: Sequence[np.ndarray], steps: int,
                 options: LoopOptions = LoopOptions(), horizon: int = 1, controller: object = None) -> None:
        _check(reference, steps)
        self.plant, self.options, self.steps, self.horizon = plant, options, int(steps), _horizon(horizon)
        self.controller = controller
        self.label, self.ts, self.abort = options.label, plant.ts, float(options.abort_error)
        self._pos, self._vel, self._acc = _read_only_views(reference)
        self._corridor = None if options.corridor is None else _read_only_views(options.corridor)
        where = self._where = _Platform.of(plant, options, self._pos.shape[1])
        self.keep, self._last = options.log, self._pos.shape[0] - 1
        self.log = LoopLog.zeros(steps if self.keep else 1, plant.data.qpos.size, self._pos.shape[1], plant.n_drives)
        self._qpos, self._data, self._half_ts = plant.data.qpos, plant.data, 0.5 * self.ts
        self._pair = len(where.metre) == 2  # (x, z): every robot of the family; any other count below
        i0, i1 = self._first = (where.metre + (0, 0))[:2]
        self._address = tuple(int(where.address[j]) for j in (i0, i1))
        self._offset = tuple(float(where.offset[j]) for j in (i0, i1))
        self._coords = [(i, int(where.address[i]), float(where.offset[i])) for i in where.metre]
        dist = options.disturbance
        self._on, self._off = (dist.start, dist.stop) if dist is not None else (-1, -1)
        self._next_event = plant.next_event_time() if options.events else math.inf
        self.k, self.done, self.status, self.events = 0, 0, "ok", []
        self.window: ReferenceWindow | None = None
        self.measurement: Any = None

    def reference_window(self, k: int) -> ReferenceWindow:
        """w(k+1 ... k+N) of step k, with the corridor's bounds; the last sample held past the
        end of the reference (nothing is applied: the window alone)."""
        return _window(self._pos, self._vel, self._acc, self._corridor, k, self.horizon, self.options.checked)

    def begin(self) -> ReferenceWindow:
        """Start step k: switch the disturbance on or off when due, apply the plant's faults and
        payload changes due now (telling the controller and the observer of a fault), and return
        the window w(k+1 ... k+N)."""
        k, plant = self.k, self.plant
        if k == self._on:
            dist = self.options.disturbance
            plant.set_platform_force(dist.force)
            self.events.append((k * self.ts, f"disturbance on: force {dist.force} N"))
        elif k == self._off:
            plant.set_platform_force((0.0, 0.0))
            self.events.append((k * self.ts, "disturbance off"))
        if self._data.time + self._half_ts >= self._next_event:  # faults and payload changes due now (as apply_events)
            self._next_event = _apply_plant_events(plant, self.controller, self.options.observer, self.label,
                                                   k * self.ts, self.events)
        n, pos = self.horizon, self._pos
        if k + n <= self._last and self._corridor is None:
            window = ReferenceWindow(pos[k + 1 : k + 1 + n], self._vel[k + 1 : k + 1 + n],
                                     self._acc[k + 1 : k + 1 + n], checked=self.options.checked)
        else:
            window = self.reference_window(k)
        self.window = window
        return window

    def measure(self) -> Any:
        """y(k): the plant's sensors at step k (``plant.measure()``), kept for ``advance``."""
        self.measurement = meas = self.plant.measure()
        return meas

    def advance(self, u: np.ndarray) -> bool:
        """Finish step k with the drive inputs u(k) (nu,) [N or N m], a float array: log the row,
        check u, show the observer, step the plant, stop at the abort error.

        Returns
        -------
        bool
            True if the run goes on; False if it stopped here (u of the wrong shape or not finite,
            the physics unstable, the tracking error above the abort error): ``status`` says why.
        """
        k, plant, label = self.k, self.plant, self.label
        t, i, qpos, log = k * self.ts, k if self.keep else 0, self._qpos, self.log
        log.qpos[i] = qpos  # true platform and drive positions at k (derived afterwards)
        log.measured[i] = self.measurement.y
        try:
            if u.shape != (plant.n_drives,):
                raise NumericalError(f"controller {label!r} returned drive forces of shape {u.shape}, "
                                     f"not ({plant.n_drives},), at t = {t:.3f} s")
            log.command[i] = u
            values = u.tolist()
            if not math.isfinite(sum(values)) and not all(map(math.isfinite, values)):  # the sum alone may overflow
                raise NumericalError(f"controller {label!r} returned non-finite drive forces {u} at t = {t:.3f} s")
        except NumericalError as exc:
            return self._stop(k + 1, f"stopped: {exc}", t)
        if self.options.observer is not None:
            self.options.observer(k, self.measurement, self.window, u)
        try:
            if self._pair:
                (a0, a1), (o0, o1) = self._address, self._offset
                y_a, y_b = qpos[a0] + o0, qpos[a1] + o1  # the true position at k, as plant.platform_position()
            else:
                y_all = [qpos[a] + o for _, a, o in self._coords]
            log.force[i] = plant.step(u)
            log.violation[i] = plant.step_loop_violation
            ref_k = self._pos[k if k < self._last else self._last]
            if self._pair:
                i0, i1 = self._first
                err = math.hypot(ref_k[i0] - y_a, ref_k[i1] - y_b)  # |w - y| of (x, z), as np.linalg.norm
            else:
                err = math.hypot(*[ref_k[j] - y for (j, _, _), y in zip(self._coords, y_all)])
            if err > self.abort:
                raise NumericalError(self._where.divergence(label, err, self.abort, t, log.qpos[i], ref_k))
        except NumericalError as exc:
            return self._stop(k + 1, f"stopped: {exc}", t)
        self.done = self.k = k + 1
        progress = self.options.progress
        if progress is not None and (k % 50 == 0 or k == self.steps - 1):
            progress(label, k + 1, self.steps)
        return True

    def stop(self, exc: BaseException) -> LoopLog:
        """Stop the run at step k for a failure of the sensors or of what computed u(k) (row k
        is not kept): ``"stopped: ..."`` for a numerical or workspace error, ``"failed: ..."``
        for any other exception."""
        self._stop(self.k, _stop_status(exc, self.label, self.k * self.ts), self.k * self.ts)
        return self.log

    def _stop(self, done: int, status: str, t: float) -> bool:
        self.status, self.done = status, done
        self.events.append((t, status))
        self.log._end(done, status, self.events, self.keep)
        return False

    def finish(self) -> LoopLog:
        """The log of the steps done, with the status and the events."""
        if self.status != "ok":
            return self.log  # ended when it stopped
        return self.log._end(self.done, self.status, self.events, self.keep)


def close_loop(plant: Any, ctrl: object, reference: Sequence[np.ndarray], steps: int,
               options: LoopOptions = LoopOptions()) -> LoopLog:
    """Close the loop of a reset controller on a reset plant for ``steps`` steps and log them.

    Parameters
    ----------
    plant : Plant
        Reset at its initial state (``reset``); stepped ``steps`` times (fewer if the run stops).
    ctrl : Controller
        Reset with the nominal model and Ts (``controllers.api.Controller``).
    reference : (position, velocity, acceleration)
        The reference in the controllers' window columns, each (n, k) [m, rad, per s, per s^2];
        row j is sample j, j = 0 the start (``references.platform_columns``).
    steps : int
        Steps K to run, >= 0.
    options : LoopOptions
        Abort error, disturbance, events, corridor, observer, logging.

    Returns
    -------
    LoopLog
        The steps logged, the status and the events.

    Raises
    ------
    ParameterError
        Arguments that do not fit (one line).
    NumericalError, WorkspaceError
        From the sensors or the controller at k = 0 (the set-up itself is wrong).
    """
    stepper = LoopStepper(plant, reference, steps, options, getattr(ctrl, "horizon", None), ctrl)
    label, keep, log = options.label, options.log, stepper.log
    diagnose = _diagnostics_method(ctrl) if options.diagnostics else None
    clock, control, ctime = time.perf_counter, ctrl.control, log.controller_time
    begin, measure, advance = stepper.begin, stepper.measure, stepper.advance
    for k in range(steps):
        window = begin()
        try:
            meas = measure()
            c0 = clock()
            u = control(k, meas, window)
            ctime[k if keep else 0] = clock() - c0
            u = _drive_forces(u, label)
            if diagnose is not None:
                log.diagnose(k if keep else 0, diagnose(), label)
        except (Exception, SystemExit) as exc:  # a sensor or controller failure (sys.exit too) stops this run only
            if k == 0 and isinstance(exc, (NumericalError, WorkspaceError)):
                raise  # nothing logged yet: the set-up itself is wrong
            return stepper.stop(exc)
        if not advance(u):
            return log
    return stepper.finish()
