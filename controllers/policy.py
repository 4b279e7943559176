"""A policy as a controller: any callable from an observation vector to drive inputs, a trained one
included (registry name ``"policy"``), and the observation it sees.

The observation at step k is one vector (``ObservationLayout``: the blocks in this order, a
block of the window row by row, sample j = 1 ... N, each row the k platform coordinates)::

    q        (nu,)    drive encoder readings [m (prismatic) or rad (rotary)]
    q_dot    (nu,)    their backward difference (q(k) - q(k-1)) / Ts [m/s or rad/s], 0 at k = 0
    y        (k,)     platform position from the encoders (the sensor's forward kinematics) [m, rad]
    y_dot    (k,)     its backward difference [m/s, rad/s], 0 at k = 0
    w        (N k,)   reference positions w(k+1) ... w(k+N) [m, rad]
    w_dot    (N k,)   reference velocities over the same samples [m/s, rad/s]
    w_ddot   (N k,)   reference accelerations [m/s^2, rad/s^2]

so its size is 2 nu + 2 k + 3 N k. These are what every controller may see (the measurement
and the window, ``controllers.api``), never the plant's state. The learning environment
(``scenarios.gym_env``) builds its observations with the same ``Observation``, so that a policy
trained there sees here exactly what it saw in training.

``make_policy(policy="package.module:name")`` makes the controller u(k) = policy(o(k)), or with
``residual_on="NAME"`` u(k) = u_NAME(k) + policy(o(k)): a residual on top of the controller
NAME (with ``residual_params``). The module is imported from ``sys.path`` (an installed package,
``PYTHONPATH``); a module beside a scenario file is reached through a factory of its own,
``"module:factory"`` (``controllers.plugins``), that returns ``PolicyController(callable)``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from sliding_star.controllers.api import BackwardDifference, ReferenceWindow, notify_fault
from sliding_star.controllers import plugins
from sliding_star.controllers.registry import register
from sliding_star.model.protocol import Model
from sliding_star.errors import ParameterError
from sliding_star.plant.plant import Measurement

__all__ = ["BLOCKS", "Observation", "ObservationLayout", "PolicyController", "base_window", "check_window", "make_policy", "policy_action",
           "resolve_policy"]

Policy = Callable[[np.ndarray], Any]

#: The observation's blocks in order: name, meaning (their sizes and units: ``ObservationLayout``).
BLOCKS = (
    ("q", "drive encoder readings"),
    ("q_dot", "backward difference of the encoder readings, 0 at k = 0"),
    ("y", "platform position from the encoders (forward kinematics)"),
    ("y_dot", "backward difference of the platform position, 0 at k = 0"),
    ("w", "reference positions w(k+1) ... w(k+N), row by row"),
    ("w_dot", "reference velocities over the window"),
    ("w_ddot", "reference accelerations over the window"),
)


def check_window(window: Any) -> int:
    """The observation's reference samples N as an int; ``ParameterError`` unless 1 ... 1000."""
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or not 1 <= window <= 1000:
        raise ParameterError(f"policy window must be a whole number of samples in 1 ... 1000, got {window!r}")
    return int(window)


@dataclass(frozen=True)
class ObservationLayout:
    """Where each block of the observation vector lies.

    Attributes
    ----------
    n_drives : int
        Drives nu.
    n_outputs : int
        Platform coordinates k.
    window : int
        Reference samples N in the observation (w(k+1) ... w(k+N)).
    """

    n_drives: int
    n_outputs: int
    window: int

    def __post_init__(self) -> None:
        check_window(self.window)

    def sizes(self) -> dict[str, int]:
        """The size of each block, in order."""
        nu, k, n = self.n_drives, self.n_outputs, self.window
        return {"q": nu, "q_dot": nu, "y": k, "y_dot": k, "w": n * k, "w_dot": n * k, "w_ddot": n * k}

    @property
    def size(self) -> int:
        """Length of the observation vector, 2 nu + 2 k + 3 N k."""
        return sum(self.sizes().values())

    def slices(self) -> dict[str, slice]:
        """Each block's slice of the observation vector (``obs[layout.slices()["y"]]`` is y(k))."""
        out, start = {}, 0
        for name, size in self.sizes().items():
            out[name] = slice(start, start + size)
            start += size
        return out

    def units(self, drive_units: tuple[str, ...], output_units: tuple[str, ...]) -> dict[str, str]:
        """The unit of each block, from the drives' input units (N: a prismatic drive read in m;
        N m: a rotary one read in rad) and the platform coordinates' units."""
        enc = ", ".join(sorted({"m" if u == "N" else "rad" for u in drive_units}))
        out = ", ".join(dict.fromkeys(output_units))
        per = lambda unit, tail: ", ".join(f"{u}{tail}" for u in unit.split(", "))  # noqa: E731
        return {"q": enc, "q_dot": per(enc, "/s"), "y": out, "y_dot": per(out, "/s"), "w": out,
                "w_dot": per(out, "/s"), "w_ddot": per(out, "/s^2")}


def _rows(a: np.ndarray, n: int) -> np.ndarray:
    """The first n rows of a window's array (N, k), the last row held if it has fewer."""
    if a.shape[0] >= n:
        return a[:n]
    return np.vstack([a, np.repeat(a[-1:], n - a.shape[0], axis=0)])


class Observation:
    """The observation vector at each step, from the measurement and the window.

    Parameters
    ----------
    layout : ObservationLayout
    ts : float
        Sampling period Ts [s] of the backward differences.
    """

    def __init__(self, layout: ObservationLayout, ts: float) -> None:
        self.layout = layout
        self._q_dot, self._y_dot = BackwardDifference(ts), BackwardDifference(ts)

    def reset(self) -> None:
        """Start a run: the next velocity estimates are zero."""
        self._q_dot.reset()
        self._y_dot.reset()

    def __call__(self, measurement: Measurement, window: ReferenceWindow) -> np.ndarray:
        """The observation (``layout.size``,) at the step of ``measurement`` with w(k+1 ... k+N)."""
        n, k = self.layout.window, self.layout.n_outputs
        q, y = np.asarray(measurement.q, dtype=float), np.asarray(measurement.y, dtype=float)
        if q.shape != (self.layout.n_drives,) or y.shape != (k,) or np.shape(window.position)[1:] != (k,):
            raise ParameterError(f"observation: expected {self.layout.n_drives} encoder readings and {k} platform "
                                 f"coordinates, got q {q.shape}, y {y.shape}, window {np.shape(window.position)}")
        return np.concatenate((q, self._q_dot.update(q), y, self._y_dot.update(y),
                               _rows(window.position, n).ravel(), _rows(window.velocity, n).ravel(),
                               _rows(window.acceleration, n).ravel()))


def resolve_policy(policy: str | Policy) -> Policy:
    """The callable a policy parameter names: ``"package.module:name"`` (``name`` may be dotted:
    an attribute of an object in the module) imported from ``sys.path``, or a callable as it is.

    Raises
    ------
    ParameterError
        One line: not a name of that form, the module not found (or broken), no such
        attribute, or not callable.
    """
    if callable(policy):
        return policy
    if not isinstance(policy, str):
        raise ParameterError(f"policy must be 'package.module:name' or a callable, got {policy!r}")
    module, _, attr = policy.partition(":")
    if not module or not attr or not all(p.isidentifier() for p in module.split(".") + attr.split(".")):
        raise ParameterError(f"policy {policy!r}: expected 'package.module:name' (Python names)")
    try:
        obj: Any = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise ParameterError(f"policy {policy!r}: module {module!r} not found on sys.path ({exc})") from None
    except Exception as exc:  # the user's module itself is broken: say where, in one line
        raise ParameterError(f"policy {policy!r}: importing {module!r} raised {type(exc).__name__}: {exc}") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ParameterError(f"policy {policy!r}: module {module!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ParameterError(f"policy {policy!r}: {attr!r} is not callable")
    return obj


def base_window(reference: ReferenceWindow, n: int) -> ReferenceWindow:
    """The window of the base controller: its own horizon's first n rows (views)."""
    if len(reference) == n:
        return reference
    cut = (lambda a: None if a is None else a[:n])  # noqa: E731
    return ReferenceWindow(reference.position[:n], reference.velocity[:n], reference.acceleration[:n],
                           cut(reference.lower), cut(reference.upper), checked=reference.checked)


class PolicyController:
    """u(k) = policy(o(k)), or u_base(k) + policy(o(k)) on top of a base controller.

    Parameters
    ----------
    policy : str or callable
        ``"package.module:name"`` or the callable itself: o (size,) -> drive inputs (nu,) [N
        or N m]. If it has a ``reset()`` method, that is called at every ``reset`` (a run).
    window : int
        Reference samples N in the observation, >= 1.
    residual_on : str
        A controller name (``controllers.make``): the policy's output is added to its drive
        inputs ("" for none).
    residual_params : dict, optional
        The base controller's parameters.

    Attributes
    ----------
    horizon : int
        max(N, the base controller's horizon).
    layout : ObservationLayout
        After ``reset``.
    """

    def __init__(self, policy: str | Policy, window: int = 10, residual_on: str = "",
                 residual_params: dict[str, Any] | None = None) -> None:
        self.name = policy if isinstance(policy, str) else getattr(policy, "__name__", type(policy).__name__)
        self.policy = resolve_policy(policy)
        self.window = check_window(window)
        if not isinstance(residual_on, str):
            raise ParameterError(f"policy residual_on must be a controller name or '', got {residual_on!r}")
        if residual_params is not None and not isinstance(residual_params, dict):
            raise ParameterError(f"policy residual_params must be a table of the base controller's parameters, "
                                 f"got {residual_params!r}")
        self.base = plugins.make(residual_on, **(residual_params or {})) if residual_on else None
        self.horizon = max(self.window, int(getattr(self.base, "horizon", 1)))
        self.layout: ObservationLayout | None = None
        self._observation: Observation | None = None

    def reset(self, model: Model, ts: float) -> None:
        """Start a run with the nominal model and Ts [s]: the observation's layout, the base
        controller, the policy's own ``reset`` if it has one."""
        self.layout = ObservationLayout(int(model.n_drives), int(model.n_outputs), self.window)
        self._observation = Observation(self.layout, ts)
        if self.base is not None:
            self.base.reset(model, ts)
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()

    def control(self, k: int, measurement: Measurement, reference: ReferenceWindow) -> np.ndarray:
        """The drive inputs u(k) (nu,) [N or N m]."""
        if self._observation is None:
            raise ParameterError("controller used before reset(model, ts)")
        action = policy_action(self.policy, self._observation(measurement, reference), self.layout.n_drives,
                               self.name)
        if self.base is None:
            return action
        return self.base.control(k, measurement, base_window(reference, self.base.horizon)) + action

    def notify_fault(self, drive: int, kind: str) -> None:
        """Tell the base controller of a drive fault (the policy is not told)."""
        if self.base is not None:
            notify_fault(self.base, drive, kind)

    def diagnostics(self) -> dict[str, float]:
        """The base controller's diagnostics, if it reports any."""
        method = getattr(self.base, "diagnostics", None)
        return method() if callable(method) else {}


def policy_action(policy: Policy, observation: np.ndarray, n_drives: int, name: str) -> np.ndarray:
    """``policy(observation)`` as a float array (nu,); raise ``ParameterError`` naming the
    policy if it is not nu numbers (a run stops there, marked failed)."""
    out = policy(observation)
    try:
        action = np.asarray(out, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"policy {name!r} did not return drive inputs: {exc}") from None
    if action.shape != (n_drives,):
        raise ParameterError(f"policy {name!r} returned shape {action.shape}, expected ({n_drives},)")
    return action


@register("policy")
def make_policy(policy: str, window: int = 10, residual_on: str = "",
                residual_params: dict[str, Any] | None = None) -> PolicyController:
    """A policy (any callable from the observation vector to drive inputs) as a controller.

    Parameters
    ----------
    policy : str
        ``"package.module:name"``: the callable o -> u (nu,) [N or N m], imported from sys.path
        (the observation o: ``controllers.policy``, docs/learning.md).
    window : int
        Reference samples N in the observation, >= 1 (as in training).
    residual_on : str
        A controller name: u = u_NAME + policy(o) ("" for none: u = policy(o)).
    residual_params : dict, optional
        Parameters of the controller ``residual_on``.
    """
    return PolicyController(policy, window, residual_on, residual_params)
