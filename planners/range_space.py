"""Dynamically optimal range-space design, the paper's section 4.2.2, eqs. (27)-(28).

The motion is given by a start point and a corridor: lower and upper bounds r_a(k) <= y <= r_b(k)
(per coordinate x, z, per sample k), which replace the desired values w. GPC on the nominal model
minimises (27)

    J = sum_j ||(ŷ(k+j) - r_a(k+j)) Q_ra(k+j)||^2 + ||(ŷ(k+j) - r_b(k+j)) Q_rb(k+j)||^2
        + sum_j ||F(k+j-1) Q_u||^2,

in the square-root form (28). Each output has two rows there, q_a (ŷ - r_a) and q_b (ŷ - r_b);
their sum of squares is, up to a constant, one row q (ŷ - r) with q^2 = q_a^2 + q_b^2 towards
the weighted point ``r = (q_a^2 r_a + q_b^2 r_b) / q^2`` between the bounds (``merged_bounds``),
so the criterion is solved with one row per output (``planners.design_criterion``): the same
minimiser as the doubled outputs C -> [C; C] with targets [r_a; r_b], in half the rows.

The penalizations follow the bounds as the paper says: a changing bound gets a higher weight,
constant bounds equal weights. Here ``q = qy (1 + gain |Δr| / Δ_ref)`` per bound, coordinate and
sample, Δr the change of that bound over one design period and Δ_ref the largest such change of
the corridor (so q is in [qy, qy (1 + gain)]).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from os import PathLike
from pathlib import Path as FilePath

import numpy as np

from sliding_star.planners.design_criterion import output_markov, solve_penalised
from sliding_star.planners.dynamic import (
    check_design_period,
    check_drive_limits,
    check_point,
    design_step,
    linear_model,
    model_terms,
    output_matrix,
    resample_design,
)
from sliding_star.planners.kinematic import KinematicConfig, plan_kinematic
from sliding_star.planners.paths import Arc, Line, Path, polyline
from sliding_star.planners.trajectory import Trajectory
from sliding_star.errors import ParameterError
from sliding_star.model.protocol import Model


@dataclass(frozen=True)
class Corridor:
    """Bounds r_a(k) <= y <= r_b(k) sampled at ts from t = 0.

    Attributes
    ----------
    lower : ndarray, shape (K, 2)
        r_a: lower bounds of x and z [m].
    upper : ndarray, shape (K, 2)
        r_b: upper bounds [m]; r_a <= r_b everywhere.
    ts : float
        Sampling period of the bounds [s]. Past the last sample the last bounds hold.
    """

    lower: np.ndarray
    upper: np.ndarray
    ts: float

    def __post_init__(self) -> None:
        lo = np.array(self.lower, dtype=float)
        hi = np.array(self.upper, dtype=float)
        if lo.ndim != 2 or lo.shape[1] != 2 or lo.shape[0] < 1 or hi.shape != lo.shape:
            raise ParameterError(f"corridor bounds r_a, r_b must both have shape (K, 2), K >= 1, got {lo.shape}, {hi.shape}")
        for name, arr in (("r_a", lo), ("r_b", hi)):
            if not np.all(np.isfinite(arr)):
                raise ParameterError(f"corridor bound {name} must be finite, sample {int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])} is not")
        bad = np.argwhere(lo > hi)
        if bad.size:
            k, i = bad[0]
            raise ParameterError(
                f"corridor bound r_a is above r_b at sample {k}, coordinate {'xz'[i]}: {lo[k, i]:.4f} > {hi[k, i]:.4f} m"
            )
        if isinstance(self.ts, bool) or not (np.isfinite(self.ts) and self.ts > 0):
            raise ParameterError(f"corridor ts must be a number of seconds in (0, inf), got {self.ts!r}")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "ts", float(self.ts))

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return (self.lower.shape[0] - 1) * self.ts

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds (n, 2), (n, 2) at times t (n,) [s], linear between samples, held past the end."""
        t = np.asarray(t, dtype=float)
        tk = np.arange(self.lower.shape[0]) * self.ts
        lo = np.column_stack([np.interp(t, tk, self.lower[:, i]) for i in range(2)])
        hi = np.column_stack([np.interp(t, tk, self.upper[:, i]) for i in range(2)])
        return lo, hi

    def contains(self, traj: Trajectory) -> np.ndarray:
        """Per sample of a 2-D trajectory: is it inside the corridor (bounds at the sample's time)?"""
        lo, hi = self.at(traj.t - traj.t[0])
        return np.all((traj.position >= lo) & (traj.position <= hi), axis=1)

    def margin(self, traj: Trajectory) -> float:
        """Smallest distance of the trajectory's samples to a bound [m] (negative: outside)."""
        lo, hi = self.at(traj.t - traj.t[0])
        return float(np.min(np.minimum(traj.position - lo, hi - traj.position)))

    @classmethod
    def around(cls, center: Trajectory, half_width: float | tuple[float, float],
               above: float | tuple[float, float] | None = None) -> "Corridor":
        """A box moving with a (2-D) centre trajectory: ``half_width`` (x, z) [m] below the centre
        (r_a) and ``above`` (x, z) [m] above it (r_b; default the same as below)."""
        widths = []
        for name, value in (("half_width", half_width), ("above", half_width if above is None else above)):
            h = np.broadcast_to(np.asarray(value, dtype=float), (2,))
            if not np.all(np.isfinite(h)) or np.any(h <= 0):
                raise ParameterError(f"corridor {name} must be > 0 m in x and z, got {value!r}")
            widths.append(h)
        if center.dim != 2:
            raise ParameterError("corridor centre must be a 2-D trajectory")
        return cls(center.position - widths[0], center.position + widths[1], center.ts)

    @classmethod
    def from_table(cls, t: np.ndarray, lower: np.ndarray, upper: np.ndarray, ts: float = 0.01) -> "Corridor":
        """Bounds given at times t (K,) [s] (from 0, strictly increasing), resampled at ts by linear
        interpolation (the last time rounded up to a whole ts, the last bounds held)."""
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
            raise ParameterError(f"corridor table: needs at least 2 finite times, got {t.size}")
        if abs(t[0]) > 1e-12:
            raise ParameterError(f"corridor table: the first time must be 0 s, got {t[0]:g} s")
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise ParameterError(f"corridor table: times must increase strictly, row {k} has t = {t[k]:g} s")
        table = cls(lower, upper, 1.0)  # validates shapes, finiteness and r_a <= r_b row by row
        if table.lower.shape[0] != t.size:
            raise ParameterError(f"corridor table: {t.size} times but {table.lower.shape[0]} rows of bounds")
        tq = np.arange(int(np.ceil(t[-1] / ts - 1e-9)) + 1) * ts
        lo = np.column_stack([np.interp(tq, t, table.lower[:, i]) for i in range(2)])
        hi = np.column_stack([np.interp(tq, t, table.upper[:, i]) for i in range(2)])
        return cls(lo, hi, ts)

    @classmethod
    def load(cls, path: str | PathLike, ts: float = 0.01) -> "Corridor":
        """A corridor from a CSV file: a header row naming the columns ``t, x_lower, z_lower, x_upper,
        z_upper`` (units in brackets allowed, in s and m), one row per time, ``#`` comment lines.

        Raises
        ------
        ParameterError
            A missing file or column, a non-numeric row, or bounds refused by ``from_table``
            (naming the file).
        """
        path = FilePath(path)
        if not path.is_file():
            raise ParameterError(f"corridor file {path} does not exist")
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip() and not ln.startswith("#")]
        if len(lines) < 3:
            raise ParameterError(f"corridor file {path}: needs a header row and at least 2 rows of bounds")
        names = [h.split("[")[0].strip() for h in lines[0].split(",")]
        missing = [c for c in TABLE_COLUMNS if c not in names]
        if missing:
            raise ParameterError(f"corridor file {path}: no column {missing[0]!r} (needs {', '.join(TABLE_COLUMNS)})")
        try:
            data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
        except ValueError as exc:
            raise ParameterError(f"corridor file {path}: a non-numeric value ({exc})") from None
        if data.ndim != 2 or data.shape[1] != len(names):
            raise ParameterError(f"corridor file {path}: every row needs {len(names)} values like the header")
        col = {nm: data[:, i] for i, nm in enumerate(names)}
        try:
            return cls.from_table(col["t"], np.column_stack([col["x_lower"], col["z_lower"]]),
                                  np.column_stack([col["x_upper"], col["z_upper"]]), ts)
        except ParameterError as exc:
            raise ParameterError(f"corridor file {path}: {exc}") from None

    def save(self, path: str | PathLike) -> FilePath:
        """Write the bounds as the CSV that ``load`` reads."""
        path = FilePath(path)
        t = np.arange(self.lower.shape[0]) * self.ts
        data = np.column_stack([t, self.lower, self.upper])
        header = ",".join(f"{c} [{'s' if c == 't' else 'm'}]" for c in TABLE_COLUMNS)
        np.savetxt(path, data, delimiter=",", fmt="%.10g", header=header, comments="")
        return path

    def reference(self, ts: float) -> Trajectory:
        """The corridor's centre (r_a + r_b) / 2 at ts as a trajectory carrying the bounds (for
        on-line corridor control); velocity and acceleration by central differences."""
        tq = np.arange(int(np.ceil(self.duration / ts - 1e-9)) + 1) * ts
        lo, hi = self.at(tq)
        center = 0.5 * (lo + hi)
        vel = np.gradient(center, ts, axis=0) if len(tq) > 1 else np.zeros_like(center)
        acc = np.gradient(vel, ts, axis=0) if len(tq) > 1 else np.zeros_like(center)
        return Trajectory(t=tq, position=center, velocity=vel, acceleration=acc, lower=lo, upper=hi)

    @classmethod
    def along(cls, path: Path, half_width: float | tuple[float, float], v_max: float, a_max: float,
              ts: float = 0.01) -> "Corridor":
        """A box of half-widths moving along a path, kinematically timed (rest to rest, order 5)."""
        center = plan_kinematic(path, KinematicConfig(ts=ts, v_max=v_max, a_max=a_max))
        return cls.around(center, half_width)


#: Columns of a corridor table file (``Corridor.load``).
TABLE_COLUMNS = ("t", "x_lower", "z_lower", "x_upper", "z_upper")


def with_corridor(center: Trajectory, corridor: Corridor) -> Trajectory:
    """The centre trajectory carrying the corridor's bounds at its sampling times."""
    lo, hi = corridor.at(center.t - center.t[0])
    return replace(center, lower=lo, upper=hi)


def one_sided_bend_corridor(start: tuple[float, float] = (-0.08, -0.04), end_x: float = 0.08, half_width: float = 0.015,
                            rise: float = 0.04, bend: tuple[float, float] = (-0.03, 0.03), v_max: float = 0.1,
                            a_max: float = 1.0, ts: float = 0.01) -> Corridor:
    """A corridor along x whose floor bends up while its ceiling stays put (a one-sided bend).

    The box of half width ``half_width`` moves from ``start`` to x = ``end_x`` (kinematic timing,
    rest to rest); in z the upper bound stays at start_z + half_width + rise, the lower bound
    rises by ``rise`` [m] as the box's centre passes x in ``bend`` (a half-cosine ramp). Only
    the floor changes there, so its penalization weighs more than the ceiling's (27)-(28).
    """
    x0, z0 = start
    center = plan_kinematic(Line((x0, z0), (end_x, z0)), KinematicConfig(ts=ts, v_max=v_max, a_max=a_max))
    x = center.position[:, 0]
    s = np.clip((x - bend[0]) / (bend[1] - bend[0]), 0.0, 1.0)
    lower = np.column_stack([x - half_width, z0 - half_width + rise * 0.5 * (1.0 - np.cos(np.pi * s))])
    upper = np.column_stack([x + half_width, np.full_like(x, z0 + half_width + rise)])
    return Corridor(lower, upper, ts)


def l_shaped_corridor(start: tuple[float, float] = (-0.07, -0.06), corner: tuple[float, float] = (0.06, -0.06),
                      end: tuple[float, float] = (0.06, 0.07), half_width: float = 0.015, v_max: float = 0.25,
                      a_max: float = 1.5, ts: float = 0.01) -> Corridor:
    """An L-shaped corridor: a box moving along x, then along z, through a sharp corner."""
    return Corridor.along(polyline([start, corner, end]), half_width, v_max, a_max, ts)


def bending_corridor(center: tuple[float, float] = (0.0, -0.08), radius: float = 0.08, start_angle: float = np.pi,
                     sweep: float = -np.pi, half_width: float = 0.015, v_max: float = 0.25, a_max: float = 1.5,
                     ts: float = 0.01) -> Corridor:
    """A bending corridor: a box moving along a circular arc (default a half circle over the top)."""
    return Corridor.along(Arc(center, radius, start_angle, sweep), half_width, v_max, a_max, ts)


@dataclass(frozen=True)
class RangeSpaceConfig:
    """Configuration of the range-space design.

    Attributes
    ----------
    ts : float
        Output sampling period [s].
    ts_design : float
        Design period of the GPC [s], a whole multiple of ts.
    n : int
        Prediction horizon N [design periods].
    n_o : int
        Initial insensitivity N_o.
    qy : float
        Base square-root penalization of both bounds [1/m], > 0.
    qu : float
        Square-root penalization of F [1/N], > 0.
    gain : float
        Extra relative weight of a changing bound, >= 0 (0: constant penalizations).
    settle : float
        Design time past the end of the corridor [s], >= 0.
    check_limits : bool
        Raise if the drive forces exceed their limits or a sample leaves the corridor.
    auto_qy : bool
        Where the design with qy leaves the corridor, use the smallest larger qy that keeps it
        inside (``plan_range_space``); False: raise, naming that qy.
    """

    ts: float = 0.002
    ts_design: float = 0.01
    n: int = 25
    n_o: int = 0
    qy: float = 1e3
    qu: float = 1.0
    gain: float = 1.0
    settle: float = 0.5
    check_limits: bool = True
    auto_qy: bool = True

    def __post_init__(self) -> None:
        check_design_period(self.ts_design, self.ts)
        if not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise ParameterError(f"range-space n must be an integer >= 1, got {self.n!r}")
        if not isinstance(self.n_o, (int, np.integer)) or not 0 <= self.n_o < self.n:
            raise ParameterError(f"range-space n_o must be an integer in [0, n-1], got {self.n_o!r}")
        for name, strict in (("qy", True), ("qu", True), ("gain", False), ("settle", False)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not np.isfinite(v) or (v <= 0 if strict else v < 0):
                raise ParameterError(f"range-space {name} must be a number in {'(0' if strict else '[0'}, inf), got {v!r}")
        for name in ("check_limits", "auto_qy"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"range-space {name} must be true or false, got {getattr(self, name)!r}")


def bound_weights(lower: np.ndarray, upper: np.ndarray, qy: float, gain: float) -> tuple[np.ndarray, np.ndarray]:
    """Penalizations Q_ra, Q_rb (K, 2) that follow the bounds (section 4.2.2).

    A changing bound weighs more: ``q = qy (1 + gain |Δr| / Δ_ref)`` with Δr the backward change of
    the bound per sample and Δ_ref the largest change of any bound; constant bounds get qy.
    """
    da = np.abs(np.diff(lower, axis=0, prepend=lower[:1]))
    db = np.abs(np.diff(upper, axis=0, prepend=upper[:1]))
    ref = max(float(np.max(da)), float(np.max(db)))
    if ref == 0.0:
        return np.full(lower.shape, qy), np.full(upper.shape, qy)
    return qy * (1.0 + gain * da / ref), qy * (1.0 + gain * db / ref)


def merged_bounds(r_a: np.ndarray, r_b: np.ndarray, q_a: np.ndarray, q_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One target and weight per output with the same minimiser as the pair of rows of (28).

    ``||q_a (y - r_a)||^2 + ||q_b (y - r_b)||^2 = ||q (y - r)||^2 + const`` (per coordinate) with
    ``q^2 = q_a^2 + q_b^2`` and ``r = (q_a^2 r_a + q_b^2 r_b) / q^2``, the weighted point between the
    bounds; the criterion then has one output row per coordinate and step instead of two.

    Returns
    -------
    r : ndarray
        Targets [m], the shape of r_a.
    q : ndarray
        Square-root penalizations [1/m], the shape of q_a.
    """
    qa2, qb2 = q_a * q_a, q_b * q_b
    q2 = qa2 + qb2
    return (qa2 * r_a + qb2 * r_b) / q2, np.sqrt(q2)


def plan_range_space(model: Model, start: object, corridor: Corridor, config: RangeSpaceConfig | None = None) -> Trajectory:
    """Design a trajectory through a corridor by range-space GPC, eqs. (27)-(28).

    If the design with ``qy`` leaves the corridor while the drives stay within their limits,
    larger ``qy`` (doubling, up to ``QY_SEARCH`` times qy) are tried: the smallest that keeps
    the trajectory inside within the drive limits is used with ``auto_qy`` (``meta["qy"]``),
    or named in the error without it.

    Parameters
    ----------
    model : Model
        The nominal model, with the platform coordinates (x, z) of the corridor (any number
        of drives).
    start : array_like, shape (2,)
        Start position [m] (at rest), inside the corridor's first box and the workspace.
    corridor : Corridor
    config : RangeSpaceConfig

    Returns
    -------
    Trajectory
        Over the corridor's duration plus ``settle``, at ts, with ``force`` and ``drive_force``;
        ``meta``: smallest margin to the bounds [m] (negative: outside), the qy used, the largest
        difference of the penalizations |q_a - q_b| [1/m], peak acceleration, peak drive force,
        effort.

    Raises
    ------
    ParameterError
        Invalid configuration, a model whose platform coordinates are not (x, z) (the corridor
        bounds x and z only), a start outside the first box, drive forces beyond the limits or
        a designed sample outside the corridor (with ``check_limits``; naming the qy that would
        keep it inside, if one does).
    WorkspaceError
        A bound or a designed sample outside the workspace.
    """
    c = config if config is not None else RangeSpaceConfig()
    if not isinstance(corridor, Corridor):
        raise ParameterError(f"range-space design needs a Corridor, got {type(corridor).__name__}")
    if tuple(model.output_names) != ("x", "z"):
        raise ParameterError(f"range-space design: the corridor bounds (x, z), but {model.name} has the platform "
                             f"coordinates ({', '.join(model.output_names)}); use the curve-based design")
    y0 = check_point(model, start, "range-space start")
    lo0, hi0 = corridor.lower[0], corridor.upper[0]
    if np.any(y0 < lo0) or np.any(y0 > hi0):
        raise ParameterError(f"range-space start ({y0[0]:.4f}, {y0[1]:.4f}) m is outside the corridor's first box")
    traj = _design(model, y0, corridor, c)
    if not c.check_limits:
        return traj
    check_drive_limits(model, traj.drive_force, "range-space design: the corridor moves too fast for the drive limits")
    if traj.meta["corridor_margin"] >= 0.0:
        return traj
    better, too_strong = _search_qy(model, y0, corridor, c)
    if better is not None and c.auto_qy:
        return better.with_meta(qy_auto=True)
    k = int(np.flatnonzero(~corridor.contains(traj))[0])
    head = (f"range-space design leaves the corridor at t = {traj.t[k]:.3f} s by {-traj.meta['corridor_margin'] * 1e3:.2f} mm "
            f"with qy = {c.qy:g} 1/m")
    if better is not None:
        raise ParameterError(f"{head}: qy = {better.meta['qy']:g} keeps it inside (or set auto_qy = true)")
    why = (f"qy = {too_strong:g} already needs more than the drive limits" if too_strong is not None
           else f"no qy up to {c.qy * QY_SEARCH:g} keeps it inside")
    raise ParameterError(f"{head}, and {why}: widen the corridor or slow it down")


#: The largest factor on qy that the search for a qy keeping the corridor tries (2^12).
QY_SEARCH = 4096.0


def _search_qy(model: Model, y0: np.ndarray, corridor: Corridor, c: RangeSpaceConfig
               ) -> tuple[Trajectory | None, float | None]:
    """The design with the smallest qy * 2^i (i = 1 ... 12) inside the corridor within the drive
    limits (or None), and the first qy tried that needed more than the drive limits (or None)."""
    lim = np.asarray(model.force_limit, dtype=float)
    for i in range(1, int(np.log2(QY_SEARCH)) + 1):
        trial = _design(model, y0, corridor, replace(c, qy=c.qy * 2.0**i))
        if np.any(np.abs(trial.drive_force) > lim[None, :]):
            return None, c.qy * 2.0**i  # stiffer designs need still more force
        if trial.meta["corridor_margin"] >= 0.0:
            return trial, None
    return None, None


def _design(model: Model, y0: np.ndarray, corridor: Corridor, c: RangeSpaceConfig) -> Trajectory:
    """The range-space design (27)-(28) from rest at y0 with the configuration c (no limits checked)."""
    n_steps = int(np.ceil((corridor.duration + c.settle) / c.ts_design - 1e-9))
    tq = np.arange(n_steps + c.n + 1) * c.ts_design
    r_a, r_b = corridor.at(tq)  # bounds at the design samples, held past the end
    q_a, q_b = bound_weights(r_a, r_b, c.qy, c.gain)
    r_merged, q_merged = merged_bounds(r_a, r_b, q_a, q_b)  # one row per output instead of two, (28)
    steps = np.arange(c.n_o, c.n)  # penalised outputs k+N_o+1 ... k+N, eq. (27)
    ny = model.n_outputs
    c_out = output_matrix(ny)  # C = [I 0] of (10)
    y, yd = y0.copy(), np.zeros(ny)
    forces = np.empty((n_steps, ny))
    sub = int(round(c.ts_design / c.ts))
    for j in range(n_steps):
        terms = model_terms(model, y, yd)
        a, b = linear_model(model, y, yd, c.ts_design, terms)  # (7)-(10) at the current state
        h, p = output_markov(a, b, c_out, c.n)  # Markov parameters C A^m B and C A^(m+1), (11)-(12)
        rows = j + 1 + steps
        u = solve_penalised(h, p, np.concatenate([y, yd]), steps, r_merged[rows], q_merged[rows], c.qu)  # (27)-(28)
        forces[j] = u[:ny]
        y, yd = design_step(model, y, yd, forces[j], c.ts_design, sub, terms)
        model.check_workspace(y, f"range-space design sample {j + 1}")
    traj = resample_design(model, y0, forces, c.ts_design, c.ts, {})
    meta = {
        "planner": "range-space",
        "start": y0.tolist(),
        "final_time": float(traj.t[-1]),
        "corridor_margin": corridor.margin(traj),
        "qy": float(c.qy),
        "max_weight_difference": float(np.max(np.abs(q_a - q_b))),
        "end_speed": float(np.linalg.norm(traj.velocity[-1])),
        "effort": float(np.sum(traj.force[:-1] ** 2) * c.ts),
        "peak_drive_force": float(np.max(np.abs(traj.drive_force))),
        "peak_acceleration": float(np.max(np.linalg.norm(traj.acceleration, axis=1))),
        "peak_speed": float(np.max(traj.speed)),
        "outputs": list(model.output_names),
        "drive_units": list(model.drive_units),
        "config": asdict(c),
    }
    return traj.with_meta(**meta)
