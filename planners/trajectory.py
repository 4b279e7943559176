"""The trajectory type shared by planners and controllers.

A ``Trajectory`` is a uniformly sampled time history of desired positions, velocities and
accelerations in 2-D (the robot's platform coordinates y = (x, z)) or 3-D (x, y, z: paths that
are planned for other robots or projected later), with an optional rotation psi and its
derivatives, and optional forces from the dynamic designs. ``window(k, N)`` gives a predictive
controller what it needs at step k: the samples k+1 ... k+N, holding the last sample past the end.

Platform coordinates: a robot's outputs y are named (``output_names`` of its model: ("x", "z"),
("x", "z", "phi"), ("x", "y", "z"), ...). In a 2-D trajectory x and z are the two position
columns, in a 3-D one x, y and z, and phi is the rotation psi; ``platform(outputs)`` and
``window(k, N, outputs)`` give them as (n, k) / (N, k) arrays in the robot's order,
``Trajectory.from_platform`` builds a trajectory from such arrays. A 3-D trajectory is a path in
space: the coordinates of a robot that moves in space (outputs with y), not of a planar one.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sliding_star.controllers.api import ReferenceWindow
from sliding_star.errors import ParameterError

#: Relative tolerance on the uniformity of the sampling times.
UNIFORM_RTOL = 1e-6
#: Format tag written into saved files.
FORMAT = "sliding-star-trajectory-1"
#: The platform coordinates a trajectory holds: x, z (2-D) or x, y, z (3-D) the position columns, phi psi.
PLATFORM_COORDINATES = ("x", "y", "z", "phi")
#: Units of the platform coordinates and of their generalised forces.
COORDINATE_UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad"}
FORCE_NAMES = {"x": "Fx", "y": "Fy", "z": "Fz", "phi": "Mphi"}
FORCE_UNITS = {"x": "N", "y": "N", "z": "N", "phi": "N m"}


def _joined_units(units: list[str] | tuple[str, ...]) -> str:
    """One unit if all columns share it, else the units of the columns joined by commas."""
    return units[0] if len(set(units)) == 1 else ", ".join(units)


def check_outputs(outputs: object) -> tuple[str, ...]:
    """A robot's output names as a tuple of distinct names from ``PLATFORM_COORDINATES``.

    Raises
    ------
    ParameterError
        Not a sequence of distinct names among x, y, z, phi.
    """
    names = (outputs,) if isinstance(outputs, str) else outputs
    try:
        names = tuple(names)  # type: ignore[arg-type]
    except TypeError:
        raise ParameterError(f"platform outputs must be names among {PLATFORM_COORDINATES}, got {outputs!r}") from None
    if not names or len(set(names)) != len(names) or any(n not in PLATFORM_COORDINATES for n in names):
        raise ParameterError(f"platform outputs must be distinct names among {PLATFORM_COORDINATES}, got {outputs!r}")
    return names  # type: ignore[return-value]


def _as_array(name: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"trajectory {name} must be numbers, got {type(value).__name__}") from None
    if shape is not None and arr.shape != shape:
        raise ParameterError(f"trajectory {name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1))[0]) if arr.ndim else 0
        raise ParameterError(f"trajectory {name} must be finite, sample {bad} is not")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Trajectory:
    """A uniformly sampled desired motion.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sampling times [s], strictly increasing and uniform (n >= 1).
    position : ndarray, shape (n, d)
        Positions, d = 2 (x, z platform coordinates) or 3 (x, y, z) [m].
    velocity : ndarray, shape (n, d)
        Velocities [m/s].
    acceleration : ndarray, shape (n, d)
        Accelerations [m/s^2].
    psi, psi_rate, psi_acceleration : ndarray, shape (n,), optional
        Rotation [rad], its rate [rad/s] and acceleration [rad/s^2] (all three or none).
    force : ndarray, shape (n, 2) to (n, 4), optional
        Resultant force F of model (5) designed by a dynamic planner, held over each sample, on
        the platform coordinates: the position columns [N] then phi [N m] (which needs psi).
    drive_force : ndarray, shape (n, nu), optional
        Drive inputs u = distribute(y, F), eq. (6) [N or N m; ``meta["drive_units"]`` if given].
    lower, upper : ndarray, shape (n, 2), optional
        A corridor r_a <= position <= r_b (x, z) of 2-D trajectories [m], both or none.
    meta : dict
        Free-form description (planner name, limits, ...); saved as JSON.
    """

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    psi: np.ndarray | None = None
    psi_rate: np.ndarray | None = None
    psi_acceleration: np.ndarray | None = None
    force: np.ndarray | None = None
    drive_force: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = _as_array("t", self.t)
        if t.ndim != 1 or t.size < 1:
            raise ParameterError(f"trajectory t must be a non-empty 1-D array of times in s, got shape {t.shape}")
        n = t.size
        if n > 1:
            dt = np.diff(t)
            if np.any(dt <= 0.0):
                i = int(np.flatnonzero(dt <= 0.0)[0])
                raise ParameterError(f"trajectory t must be strictly increasing, t[{i + 1}] = {t[i + 1]} <= t[{i}] = {t[i]}")
            if np.max(np.abs(dt - dt[0])) > UNIFORM_RTOL * dt[0] + 1e-12:
                raise ParameterError("trajectory t must be uniformly sampled (one sampling period Ts)")
        pos = _as_array("position", self.position)
        if pos.ndim != 2 or pos.shape[0] != n or pos.shape[1] not in (2, 3):
            raise ParameterError(f"trajectory position must have shape ({n}, 2) or ({n}, 3), got {pos.shape}")
        d = pos.shape[1]
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "velocity", _as_array("velocity", self.velocity, (n, d)))
        object.__setattr__(self, "acceleration", _as_array("acceleration", self.acceleration, (n, d)))
        rot = (self.psi, self.psi_rate, self.psi_acceleration)
        if any(r is not None for r in rot):
            if any(r is None for r in rot):
                raise ParameterError("trajectory psi, psi_rate and psi_acceleration must be given together")
            for name in ("psi", "psi_rate", "psi_acceleration"):
                object.__setattr__(self, name, _as_array(name, getattr(self, name), (n,)))
        if self.force is not None:
            force = _as_array("force", self.force)
            k = d + (1 if self.psi is not None else 0)
            if force.ndim != 2 or force.shape[0] != n or not 2 <= force.shape[1] <= k:
                shapes = f"({n}, 2) to ({n}, {k})" if k > 2 else f"({n}, 2) (({n}, 3) needs psi)"
                raise ParameterError(f"trajectory force must have shape {shapes}, got {force.shape}")
            object.__setattr__(self, "force", force)
        if self.drive_force is not None:
            drive = _as_array("drive_force", self.drive_force)
            if drive.ndim != 2 or drive.shape[0] != n or drive.shape[1] < 1:
                raise ParameterError(f"trajectory drive_force must have shape ({n}, nu), nu >= 1, got {drive.shape}")
            object.__setattr__(self, "drive_force", drive)
        if (self.lower is None) != (self.upper is None):
            raise ParameterError("trajectory corridor bounds lower and upper must be given together")
        if self.lower is not None:
            lo, hi = _as_array("lower", self.lower, (n, 2)), _as_array("upper", self.upper, (n, 2))
            if np.any(lo > hi):
                k = int(np.flatnonzero(np.any(lo > hi, axis=1))[0])
                raise ParameterError(f"trajectory corridor bound lower is above upper at sample {k}")
            object.__setattr__(self, "lower", lo)
            object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "meta", dict(self.meta))

    # ------------------------------------------------------------------------------ properties
    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def dim(self) -> int:
        """Number of position coordinates d (2 or 3)."""
        return int(self.position.shape[1])

    @property
    def ts(self) -> float:
        """Sampling period Ts [s] (0.0 for a single sample)."""
        if self.t.size < 2:
            return 0.0
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def axes(self) -> tuple[str, ...]:
        """Names of the position columns: ("x", "z") or ("x", "y", "z")."""
        return ("x", "z") if self.dim == 2 else ("x", "y", "z")

    def _force_axes(self) -> tuple[str, ...]:
        return (self.axes + (("phi",) if self.psi is not None else ()))[: self.force.shape[1]]

    def in_space(self) -> "Trajectory":
        """The 2-D trajectory as a 3-D one in the plane y = 0 (itself if it is 3-D)."""
        if self.dim == 3:
            return self
        lift = lambda a: None if a is None else np.insert(np.asarray(a), 1, 0.0, axis=1)  # noqa: E731
        return replace(self, position=lift(self.position), velocity=lift(self.velocity),
                       acceleration=lift(self.acceleration),
                       force=None if self.force is None else np.insert(self.force, 1, 0.0, axis=1))

    @property
    def speed(self) -> np.ndarray:
        """Speed |v| (n,) [m/s]."""
        return np.linalg.norm(self.velocity, axis=1)

    # --------------------------------------------------------------------------------- window
    def platform(self, outputs: tuple[str, ...] = ("x", "z")) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration in a robot's platform coordinates.

        Parameters
        ----------
        outputs : tuple of str
            The robot's output names in order (``model.output_names``): ("x", "z"),
            ("x", "z", "phi"), ("x", "y", "z"), ...; x, (y,) z the position columns, phi the
            rotation psi.

        Returns
        -------
        position, velocity, acceleration : ndarray, shape (n, k)
            [m, rad], [m/s, rad/s], [m/s^2, rad/s^2] in the order of ``outputs``.

        Raises
        ------
        ParameterError
            A 3-D trajectory for outputs without y (or a 2-D one for outputs with y), outputs
            with phi but no psi, or a trajectory that turns the platform (nonzero psi) for
            outputs without phi.
        """
        return self._platform_rows(slice(None), check_outputs(outputs))

    def _platform_rows(self, idx: slice | np.ndarray, outputs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        names = ", ".join(outputs)
        if self.dim != 2 and "y" not in outputs:
            raise ParameterError(f"a 3-D trajectory (x, y, z) is a path in space, not platform coordinates ({names}): "
                                 "plan a 2-D path in (x, z)")
        if self.dim == 2 and "y" in outputs:
            raise ParameterError(f"a 2-D trajectory (x, z) lies in a plane, the platform coordinates ({names}) are in "
                                 "space: plan a 3-D path (x, y, z)")
        if "phi" in outputs and self.psi is None:
            raise ParameterError(f"the platform coordinates ({names}) include the orientation phi, but the trajectory "
                                 "has no rotation psi (plan one with psi_final)")
        if "phi" not in outputs and self.psi is not None and np.any(self.psi != 0.0):
            raise ParameterError(f"the trajectory turns the platform (psi up to {np.max(np.abs(self.psi)):.4g} rad), but "
                                 f"the platform coordinates ({names}) have no orientation phi")
        if outputs == ("x", "z"):
            return self.position[idx].copy(), self.velocity[idx].copy(), self.acceleration[idx].copy()
        cols, axes = [], self.axes
        for array, rot in ((self.position, self.psi), (self.velocity, self.psi_rate),
                           (self.acceleration, self.psi_acceleration)):
            cols.append(np.column_stack([rot[idx] if name == "phi" else array[idx, axes.index(name)]
                                         for name in outputs]))
        return cols[0], cols[1], cols[2]

    @classmethod
    def from_platform(cls, t: np.ndarray, outputs: tuple[str, ...], position: np.ndarray, velocity: np.ndarray,
                      acceleration: np.ndarray, **fields: Any) -> "Trajectory":
        """A trajectory from arrays (n, k) in platform coordinates ``outputs`` (the inverse of
        ``platform``): x and z (2-D; with y: x, y, z, 3-D) become the position columns, phi the
        rotation psi.

        ``fields`` are the other attributes (force, drive_force, lower, upper, meta).

        Raises
        ------
        ParameterError
            Outputs without x or z, or arrays whose width is not len(outputs).
        """
        outputs = check_outputs(outputs)
        if "x" not in outputs or "z" not in outputs:
            raise ParameterError(f"a trajectory needs the platform coordinates x and z, got ({', '.join(outputs)})")
        axes = ("x", "y", "z") if "y" in outputs else ("x", "z")
        arrays = [np.asarray(a, dtype=float) for a in (position, velocity, acceleration)]
        for name, a in zip(("position", "velocity", "acceleration"), arrays):
            if a.ndim != 2 or a.shape[1] != len(outputs):
                raise ParameterError(f"trajectory {name} in ({', '.join(outputs)}) must have shape (n, {len(outputs)}), "
                                     f"got {a.shape}")
        xz = [a[:, [outputs.index(n) for n in axes]] for a in arrays]
        if "phi" in outputs:
            ip = outputs.index("phi")
            fields.update(psi=arrays[0][:, ip], psi_rate=arrays[1][:, ip], psi_acceleration=arrays[2][:, ip])
        return cls(t=t, position=xz[0], velocity=xz[1], acceleration=xz[2], **fields)

    # --------------------------------------------------------------------------------- window
    def window(self, k: int, n: int, outputs: tuple[str, ...] = ("x", "z")) -> ReferenceWindow:
        """Reference for a predictive controller at step k: samples k+1 ... k+N.

        Indices past the last sample hold the last sample (position, velocity and acceleration
        alike). A 3-D trajectory has windows for outputs with y.

        Parameters
        ----------
        k : int
            Current step (sample index of the measurement), k >= 0.
        n : int
            Horizon N >= 1 [samples].
        outputs : tuple of str
            The robot's platform coordinates in order (``model.output_names``; see ``platform``).

        Returns
        -------
        controllers.api.ReferenceWindow
            position, velocity, acceleration of shape (N, k) (and the corridor's lower, upper
            bounds if the trajectory has them, ``corridor``: a corridor bounds x and z only).
        """
        outputs = check_outputs(outputs)
        if self.dim != 2 and "y" not in outputs:
            raise ParameterError(f"window() needs a 2-D trajectory in platform coordinates (x, z), this one is {self.dim}-D")
        if int(n) != n or n < 1:
            raise ParameterError(f"window horizon N must be an integer >= 1, got {n!r}")
        if int(k) != k or k < 0:
            raise ParameterError(f"window step k must be an integer >= 0, got {k!r}")
        idx = np.clip(np.arange(int(k) + 1, int(k) + 1 + int(n)), 0, len(self) - 1)
        position, velocity, acceleration = self._platform_rows(idx, outputs)
        lower = upper = None
        if self.lower is not None:
            lower, upper = (a[idx] for a in self.corridor(outputs))
        return ReferenceWindow(position=position, velocity=velocity, acceleration=acceleration, lower=lower, upper=upper)

    def corridor(self, outputs: tuple[str, ...] = ("x", "z")) -> tuple[np.ndarray, np.ndarray] | None:
        """The corridor's bounds r_a, r_b (n, k) in the platform coordinates ``outputs``, or None.

        A corridor bounds x and z [m]; the other outputs (y, phi) are not bounded by it: their
        bounds are -inf and inf.
        """
        if self.lower is None:
            return None
        outputs = check_outputs(outputs)
        n = len(self)
        lo, hi = np.full((n, len(outputs)), -np.inf), np.full((n, len(outputs)), np.inf)
        for i, name in enumerate(outputs):
            if name in ("x", "z"):
                lo[:, i], hi[:, i] = self.lower[:, "xz".index(name)], self.upper[:, "xz".index(name)]
        return lo, hi

    def sample(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at sample k (held past either end)."""
        i = int(np.clip(k, 0, len(self) - 1))
        return self.position[i].copy(), self.velocity[i].copy(), self.acceleration[i].copy()

    def with_meta(self, **meta: Any) -> "Trajectory":
        """A copy with entries added to ``meta``."""
        return replace(self, meta={**self.meta, **meta})

    # ---------------------------------------------------------------------------------- files
    def _columns(self) -> list[tuple[str, str, np.ndarray]]:
        axes = self.axes
        cols: list[tuple[str, str, np.ndarray]] = [("t", "s", self.t)]
        for j, a in enumerate(axes):
            cols.append((a, "m", self.position[:, j]))
        for j, a in enumerate(axes):
            cols.append((f"v{a}", "m/s", self.velocity[:, j]))
        for j, a in enumerate(axes):
            cols.append((f"a{a}", "m/s^2", self.acceleration[:, j]))
        if self.psi is not None:
            cols += [("psi", "rad", self.psi), ("psi_rate", "rad/s", self.psi_rate),
                     ("psi_acceleration", "rad/s^2", self.psi_acceleration)]
        if self.force is not None:
            cols += [(FORCE_NAMES[a], FORCE_UNITS[a], self.force[:, j]) for j, a in enumerate(self._force_axes())]
        if self.drive_force is not None:
            units = self.meta.get("drive_units") or ("N",) * self.drive_force.shape[1]
            cols += [(f"u{i + 1}", str(units[i]), self.drive_force[:, i]) for i in range(self.drive_force.shape[1])]
        if self.lower is not None:
            cols += [("x_lower", "m", self.lower[:, 0]), ("z_lower", "m", self.lower[:, 1]),
                     ("x_upper", "m", self.upper[:, 0]), ("z_upper", "m", self.upper[:, 1])]
        return cols

    def save(self, path: str | Path) -> Path:
        """Write the trajectory to ``.csv`` or ``.npz`` (chosen by the suffix).

        CSV: comment lines ``# format: ...`` and ``# meta: {json}``, then a header row of
        ``name [unit]`` columns (t, x, z or x, y, z, vx..., ax..., optional psi, psi_rate,
        psi_acceleration, Fx, Fz (and Mphi for a turning platform), u1..u_nu), then one row per
        sample with 17 significant digits.
        NPZ: one array per field plus ``format``, ``units`` and ``meta`` (JSON strings).
        """
        path = Path(path)
        suffix = path.suffix.lower()
        cols = self._columns()
        if suffix == ".csv":
            header = ",".join(f"{name} [{unit}]" for name, unit, _ in cols)
            data = np.column_stack([c for _, _, c in cols])
            with path.open("w", encoding="utf-8") as fh:
                fh.write(f"# format: {FORMAT}\n")
                fh.write(f"# meta: {json.dumps(self.meta, default=str)}\n")
                fh.write(header + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.17g")
        elif suffix == ".npz":
            arrays = {f: getattr(self, f) for f in ("t", "position", "velocity", "acceleration", "psi", "psi_rate",
                                                   "psi_acceleration", "force", "drive_force", "lower", "upper")
                      if getattr(self, f) is not None}
            units = {"t": "s", "position": "m", "velocity": "m/s", "acceleration": "m/s^2", "psi": "rad",
                     "psi_rate": "rad/s", "psi_acceleration": "rad/s^2", "force": _joined_units(
                         [FORCE_UNITS[a] for a in self._force_axes()] if self.force is not None else []),
                     "drive_force": _joined_units(self.meta.get("drive_units") or ["N"]), "lower": "m", "upper": "m"}
            np.savez(path, format=FORMAT, units=json.dumps({k: units[k] for k in arrays}),
                     meta=json.dumps(self.meta, default=str), **arrays)
        else:
            raise ParameterError(f"trajectory file {path}: the suffix must be .csv or .npz, got {path.suffix!r}")
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Trajectory":
        """Read a trajectory written by ``save`` (``.csv`` or ``.npz``).

        Raises
        ------
        ParameterError
            Missing file, unknown suffix, or a file that is not a trajectory (names the file).
        """
        path = Path(path)
        if not path.is_file():
            raise ParameterError(f"trajectory file {path} does not exist")
        suffix = path.suffix.lower()
        if suffix == ".npz":
            try:
                with np.load(path, allow_pickle=False) as z:
                    kw: dict[str, Any] = {k: z[k] for k in z.files if k not in ("format", "units", "meta")}
                    meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
            except (OSError, ValueError, KeyError) as exc:
                raise ParameterError(f"trajectory file {path} cannot be read: {exc}") from None
            for req in ("t", "position", "velocity", "acceleration"):
                if req not in kw:
                    raise ParameterError(f"trajectory file {path} has no array {req!r}")
            return cls(meta=meta, **kw)
        if suffix != ".csv":
            raise ParameterError(f"trajectory file {path}: the suffix must be .csv or .npz, got {path.suffix!r}")
        meta, header = {}, None
        with path.open(encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("# meta:"):
                    try:
                        meta = json.loads(line[len("# meta:"):])
                    except json.JSONDecodeError:
                        meta = {}
                elif not line.startswith("#"):
                    header = line.strip()
                    break
            try:
                data = np.loadtxt(fh, delimiter=",", ndmin=2)
            except ValueError as exc:
                raise ParameterError(f"trajectory file {path} has a non-numeric row: {exc}") from None
        if header is None:
            raise ParameterError(f"trajectory file {path} has no header row")
        names = [h.split("[")[0].strip() for h in header.split(",")]
        if data.size and data.shape[1] != len(names):
            raise ParameterError(f"trajectory file {path}: {data.shape[1]} columns but {len(names)} header names")
        col = {nm: data[:, i] for i, nm in enumerate(names)}
        axes = ("x", "y", "z") if "y" in col else ("x", "z")
        try:
            kw = {
                "t": col["t"],
                "position": np.column_stack([col[a] for a in axes]),
                "velocity": np.column_stack([col[f"v{a}"] for a in axes]),
                "acceleration": np.column_stack([col[f"a{a}"] for a in axes]),
            }
        except KeyError as exc:
            raise ParameterError(f"trajectory file {path} has no column {exc.args[0]!r}") from None
        if "psi" in col:
            kw.update(psi=col["psi"], psi_rate=col["psi_rate"], psi_acceleration=col["psi_acceleration"])
        if "Fx" in col:
            kw["force"] = np.column_stack([col[FORCE_NAMES[a]] for a in PLATFORM_COORDINATES if FORCE_NAMES[a] in col])
        if "u1" in col:
            nu = next(i for i in range(1, len(names) + 2) if f"u{i}" not in col) - 1
            kw["drive_force"] = np.column_stack([col[f"u{i}"] for i in range(1, nu + 1)])
        if "x_lower" in col:
            kw["lower"] = np.column_stack([col["x_lower"], col["z_lower"]])
            kw["upper"] = np.column_stack([col["x_upper"], col["z_upper"]])
        return cls(meta=meta, **kw)


def effort(force: np.ndarray, ts: float) -> float:
    """Input effort ``sum ||F(k)||^2 Ts`` of forces held over each sample [N^2 s].

    Parameters
    ----------
    force : ndarray, shape (n, m)
        Forces held (zero-order hold) over [k Ts, (k+1) Ts) [N].
    ts : float
        Sampling period [s].
    """
    force = np.asarray(force, dtype=float)
    return float(np.sum(force**2) * ts)
