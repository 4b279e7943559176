"""The pieces every recording shares: timelines, entity paths, colours, sizes and the columnar writer.

The constants and :func:`controller_path` here are the single source of the entity paths listed
in ``docs/recording.md``; the 2-D points (x, z) of the vertical plane are drawn in 3-D at y = 0
with z up.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence

import numpy as np
import pyarrow as pa
import rerun as rr

__all__ = [
    "BASES", "CONTROLLERS", "CONTROLLER_COLORS", "DRIVE_COLORS", "ERROR_MM", "ERROR_MRAD", "GUIDES", "REFERENCE",
    "REFERENCE_PATH", "REFERENCE_POINT", "SUMMARY", "TIMELINE_STEP", "TIMELINE_TIME", "Writer", "controller_path",
    "drive_colors", "indexes", "recording_id", "strips", "xyz",
]

#: Timeline of simulated time (a duration; the viewer shows seconds).
TIMELINE_TIME = "time"
#: Timeline of control steps k = round(t / Ts).
TIMELINE_STEP = "step"

#: Static line strips: the linear guides of the prismatic drives over their drive range [m].
GUIDES = "/robot/guides"
#: Static points: the axes of the rotary drives [m].
BASES = "/robot/bases"
#: Static line strip: the whole planned reference path w [m].
REFERENCE_PATH = "/robot/reference/path"
#: Animated point: the reference w(k) [m].
REFERENCE_POINT = "/robot/reference/point"
#: Root of the reference's scalar series per platform coordinate, ``/reference/{x,z,phi}`` [m, rad].
REFERENCE = "/reference"
#: Static markdown document: scenario, seed, Ts, controllers and their RMS errors.
SUMMARY = "/summary"
#: Root of the per-controller entity trees, ``/controllers/{label}/...``.
CONTROLLERS = "/controllers"
#: Per-controller subtree of the position errors in mm (``x``, ``z``, ``norm``) that the plots show.
ERROR_MM = "error_mm"
#: Per-controller subtree of the orientation error in mrad (``phi``) that the plots show.
ERROR_MRAD = "error_mrad"

#: Controller colours (matplotlib's tab10), in scenario order.
CONTROLLER_COLORS = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
]
#: Drive colours (ColorBrewer's Dark2), drive 1, 2, ... (as in the figures).
DRIVE_COLORS = [(27, 158, 119), (217, 95, 2), (117, 112, 179), (231, 41, 138), (102, 166, 30), (230, 171, 2)]


def controller_path(label: str, *parts: str) -> str:
    """Entity path of a controller's item, e.g. ``controller_path("gpc", "error", "norm")``.

    The label is escaped with :func:`rerun.escape_entity_path_part`, so any label is safe.
    """
    return "/".join([CONTROLLERS, rr.escape_entity_path_part(label), *parts])


def recording_id(scenario: str, seed: int, labels: Sequence[str] = ()) -> str:
    """The fixed recording id of a run: a UUID-5 of the scenario name, the seed and the labels of
    the controllers run (so that runs of other controllers open as other recordings in one viewer)."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"sliding-star:{scenario}:{int(seed)}:{','.join(labels)}"))


def drive_colors(n: int) -> list[tuple[int, int, int]]:
    """Colours of drives 1..n (the palette repeats beyond its length)."""
    return [DRIVE_COLORS[i % len(DRIVE_COLORS)] for i in range(n)]


def xyz(points: np.ndarray, names: tuple[str, ...] | None = None) -> np.ndarray:
    """(..., k) platform points → (..., 3) points in space: by default (x, z) of the vertical
    plane (further columns ignored) at y = 0; with ``names`` (the outputs) the columns named x,
    y, z where they are (a missing one 0)."""
    points = np.asarray(points, dtype=float)
    out = np.zeros(points.shape[:-1] + (3,))
    if names is None or "y" not in names:
        out[..., 0] = points[..., 0]
        out[..., 2] = points[..., 1]
        return out
    for axis, name in enumerate("xyz"):
        if name in names and names.index(name) < points.shape[-1]:
            out[..., axis] = points[..., names.index(name)]
    return out


def position_columns(units: tuple[str, ...]) -> list[int]:
    """The columns of the platform coordinates in metres."""
    return [i for i, unit in enumerate(units) if unit == "m"]


def error_norm(error: np.ndarray, units: tuple[str, ...]) -> np.ndarray:
    """|e| (K,) of the position part of errors (K, k) [m] (hypot of the planar pair)."""
    e = np.asarray(error, dtype=float)[:, position_columns(units)]
    return np.hypot(e[:, 0], e[:, 1]) if e.shape[1] == 2 else np.linalg.norm(e, axis=1)


#: Arrow types of a 3-D point and of a line strip (Rerun's ``LineStrip3D``: a list of points).
_POINT = pa.list_(pa.field("item", pa.float32(), nullable=False), 3)
_STRIP = pa.list_(pa.field("item", _POINT, nullable=False))


def strips(points: np.ndarray) -> pa.Array:
    """Line strips (n, p, 3) of p points each [m] as one Arrow array, built without a Python loop over
    the strips (what ``LineStrips3D.columns`` accepts as it is)."""
    points = np.asarray(points, dtype=np.float32)
    n, p = points.shape[:2]
    inner = pa.FixedSizeListArray.from_arrays(pa.array(points.reshape(-1)), type=_POINT)
    return pa.ListArray.from_arrays(pa.array(np.arange(0, n * p + 1, p, dtype=np.int32)), inner, type=_STRIP)


def indexes(t: np.ndarray, ts: float) -> list:
    """The two time columns (``time``, ``step``) of samples at times t [s] with period ts [s]."""
    t = np.asarray(t, dtype=float)
    step = np.rint(t / ts).astype(np.int64)
    return [
        # Rounded to whole nanoseconds here: rerun truncates float seconds (0.006 s → 5999999 ns).
        rr.TimeColumn(TIMELINE_TIME, duration=np.rint(t * 1e9).astype("timedelta64[ns]")),
        rr.TimeColumn(TIMELINE_STEP, sequence=step),
    ]


class Writer:
    """One recording being written (holds the stream; no global Rerun state)."""

    def __init__(self, rec: rr.RecordingStream):
        self.rec = rec

    def columns(self, entity: str, index: list, columns) -> None:
        self.rec.send_columns(entity, indexes=index, columns=columns, strict=True)

    def static(self, entity: str, archetype) -> None:
        self.rec.log(entity, archetype, static=True, strict=True)

    def scalars(self, entity: str, index: list, values: np.ndarray, names, colors, widths=1.5):
        """A scalar series; ``values`` (K,) gives one line, (K, n) gives n lines."""
        values = np.asarray(values, dtype=np.float64)
        k = values.shape[0]
        n = 1 if values.ndim == 1 else values.shape[1]
        names = [names] if isinstance(names, str) else list(names)
        self.static(entity, rr.SeriesLines(names=names, colors=colors, widths=[widths] * n))
        cols = rr.Scalars.columns(scalars=values.reshape(-1))
        if n > 1:
            cols = cols.partition(np.full(k, n, dtype=np.int64))
        self.columns(entity, index, cols)
