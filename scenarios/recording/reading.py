"""Read a recording back: its entity paths and its scalar series, with :class:`rerun.chunk.RrdReader`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun.chunk as rrc

from scenarios.recording.run_recording import TIMELINE_TIME

__all__ = ["entity_paths", "read_scalar_series"]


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
