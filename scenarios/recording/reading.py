"""Read a recording back with :class:`rerun.chunk.RrdReader`: its entity paths, its recording
properties, its scalar series and any component (the drawn robot's points, strips and boxes), for
the recording of any robot of the family."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun.chunk as rrc

from sliding_star.scenarios.recording.entities import TIMELINE_TIME

__all__ = ["entity_paths", "read_component", "read_properties", "read_scalar_series"]

_PROPERTIES = "/__properties"


def entity_paths(path: Path) -> list[str]:
    """Sorted entity paths that hold data in the recording at ``path`` (recording properties,
    which Rerun keeps under ``/__properties``, are not listed)."""
    schema = rrc.RrdReader(Path(path)).store().schema()
    return sorted(set(schema.entity_paths()))


def read_scalar_series(
    path: Path, entity: str, *, timeline: str = TIMELINE_TIME
) -> tuple[np.ndarray, np.ndarray]:
    """Read one scalar series back from a recording with :class:`rerun.chunk.RrdReader`.

    Parameters
    ----------
    path : Path
        The ``.rrd`` file.
    entity : str
        Entity path of a ``Scalars`` series, e.g. ``controller_path("gpc", "error", "norm")``.
    timeline : str
        ``"time"`` gives times in seconds (float), ``"step"`` gives step indices (int).

    Returns
    -------
    times : ndarray, shape (K,)
        Sorted by time.
    values : ndarray, shape (K,) or (K, n)
        The logged values (float64, exactly as logged); (K, n) for series with n lines, e.g. the
        three drives of ``force`` and ``current``.

    Raises
    ------
    KeyError
        If the recording has no scalar data at ``entity`` on ``timeline``.
    """
    if not entity.startswith("/"):
        entity = "/" + entity
    store = rrc.RrdReader(Path(path)).store()
    times, offsets, flat = [], [], []
    for chunk in store.stream().filter(content=entity).to_chunks():
        if chunk.entity_path != entity or chunk.is_static or chunk.is_empty:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if timeline not in names or "Scalars:scalars" not in names:
            continue
        index = batch.column(names.index(timeline))
        values = batch.column(names.index("Scalars:scalars"))
        if timeline == TIMELINE_TIME:
            times.append(index.cast("int64").to_numpy(zero_copy_only=False) * 1e-9)
        else:
            times.append(index.to_numpy(zero_copy_only=False).astype(np.int64))
        lengths = values.value_lengths().to_numpy(zero_copy_only=False)
        offsets.append(lengths)
        flat.append(values.flatten().to_numpy(zero_copy_only=False).astype(np.float64))
    if not times:
        raise KeyError(f"{path}: no scalar series at entity {entity!r} on timeline {timeline!r}")
    t = np.concatenate(times)
    lengths = np.concatenate(offsets)
    v = np.concatenate(flat)
    width = int(lengths[0])
    if not np.all(lengths == width):
        raise ValueError(f"{path}: entity {entity!r} has rows of different lengths")
    v = v.reshape(-1, width) if width != 1 else v
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def read_component(path: Path, entity: str, component: str, *, timeline: str = TIMELINE_TIME
                   ) -> tuple[np.ndarray | None, list]:
    """Read one component of an entity back, e.g. ``("/controllers/gpc/robot/platform",
    "Points3D:positions")`` or ``("/robot/guides", "LineStrips3D:strips")``.

    Returns
    -------
    times : ndarray, shape (K,), or None
        The rows' times (seconds on ``"time"``, steps on ``"step"``), sorted; None for static data.
    rows : list of ndarray
        Per row the component's values as float64 arrays, e.g. (n, 3) points of a Points3D row or
        (n, 2, 3) for n strips of two points each; for static data one row.

    Raises
    ------
    KeyError
        If the recording has no such component at ``entity``.
    """
    if not entity.startswith("/"):
        entity = "/" + entity
    store = rrc.RrdReader(Path(path)).store()
    static, times, rows = [], [], []
    for chunk in store.stream().filter(content=entity).to_chunks():
        if chunk.entity_path != entity or chunk.is_empty:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if component not in names:
            continue
        values = [None if v is None else np.asarray(v, dtype=np.float64)
                  for v in batch.column(names.index(component)).to_pylist()]
        if chunk.is_static:
            static += [v for v in values if v is not None]
        elif timeline in names:
            index = batch.column(names.index(timeline))
            t = index.cast("int64").to_numpy(zero_copy_only=False)
            times.append(t * 1e-9 if timeline == TIMELINE_TIME else t)
            rows += values
    if times:
        t = np.concatenate(times)
        order = np.argsort(t, kind="stable")
        return t[order], [rows[i] for i in order]
    if static:
        return None, static[-1:]
    raise KeyError(f"{path}: no component {component!r} at entity {entity!r}")


def read_properties(path: Path) -> dict:
    """The recording properties written with the run (``name`` and ``run``: scenario, seed, ts_s,
    controllers, robot, outputs, output_units, drive_units), as plain Python values."""
    store = rrc.RrdReader(Path(path)).store()
    out: dict = {}
    for chunk in store.stream().filter(content=f"{_PROPERTIES}/**").to_chunks():
        batch = chunk.to_record_batch()
        group = chunk.entity_path[len(_PROPERTIES):].strip("/") or "recording"
        for name in batch.schema.names:
            if name.startswith("rerun."):  # the row ids
                continue
            values = batch.column(name).to_pylist()
            last = values[-1] if values else None
            out.setdefault(group, {})[name.split(":", 1)[-1]] = last[0] if isinstance(last, list) and len(last) == 1 \
                else last
    return out
