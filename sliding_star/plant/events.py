"""Timed events of a plant: drive faults and payload changes.

A fault makes a drive's force (torque) zero or holds it at its last value from the next step
on; a payload change replaces the payload compiled into the platform's mass. ``DriveEvents``
keeps them in time order and applies those due at a sampling instant (``apply_events``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sliding_star.errors import ParameterError
from sliding_star.plant.effects import PlantEffects

__all__ = ["DriveEvents", "PlantEvent"]


@dataclass(frozen=True)
class PlantEvent:
    """Something that happened to the plant at a sampling instant.

    Attributes
    ----------
    t : float
        Time [s].
    kind : str
        ``"fault"`` or ``"payload"``.
    text : str
        One line for logs and recordings.
    drive : int
        The failed drive (1..nu) of a fault, else 0.
    fault : str
        ``"zero"`` or ``"stuck"`` for a fault, else ``""``.
    """

    t: float
    kind: str
    text: str
    drive: int = 0
    fault: str = ""


class DriveEvents:
    """Timed drive faults and payload changes of a plant (``sliding_star.plant.plant.Plant``).

    The plant sets ``model``, ``data``, ``ts``, ``n_drives``, ``drive_units``, ``last_u``,
    ``_platform_body``, ``_platform_mass`` (the compiled platform mass) and ``_payload0`` (the
    payload already in it), calls ``_schedule_events`` in ``reset`` and applies ``failed``,
    ``_working`` and ``_stuck`` to the drive inputs in ``step``.
    """

    def _schedule_events(self, effects: PlantEffects) -> None:
        """Restore the compiled platform mass and schedule the effects' faults and payload changes."""
        self.model.body_mass[self._platform_body] = self._platform_mass
        timed = [(f.time, 0, f) for f in effects.faults] + [(c.time, 1, c) for c in effects.payload_changes]
        self._pending = sorted(timed, key=lambda e: (e[0], e[1]))
        self.events: list[PlantEvent] = []
        self.failed: dict[int, str] = {}  # drive number -> fault kind
        self._stuck = np.zeros(self.n_drives)
        self._working = np.ones(self.n_drives)

    def apply_events(self) -> list[PlantEvent]:
        """Apply the faults and payload changes due by now (time >= their time - Ts/2).

        Returns
        -------
        list of PlantEvent
            The events applied in this call (also appended to ``events``).
        """
        now = float(self.data.time)
        out = []
        while self._pending and self._pending[0][0] <= now + 0.5 * self.ts:
            _, order, ev = self._pending.pop(0)
            if order == 0:
                out.append(self.fail_drive(ev.drive, ev.kind))
            else:
                out.append(self.set_payload(ev.payload))
        return out

    def next_event_time(self) -> float:
        """Time [s] of the next pending fault or payload change (inf if none): ``apply_events``
        applies it once ``time + Ts/2`` reaches it."""
        return self._pending[0][0] if self._pending else math.inf

    def fail_drive(self, drive: int, kind: str = "zero") -> PlantEvent:
        """Drive ``drive`` (1..nu) fails now: its force (torque) becomes zero (``"zero"``) or stays
        at the value last applied (``"stuck"``) from the next ``step`` on."""
        n = self.n_drives
        if isinstance(drive, bool) or drive not in range(1, n + 1):
            span = "1, 2 or 3" if n == 3 else f"1..{n}"
            raise ParameterError(f"faulty drive must be {span}, got {drive!r}")
        if kind not in ("zero", "stuck"):
            raise ParameterError(f"fault kind must be 'zero' or 'stuck', got {kind!r}")
        drive = int(drive)
        i = drive - 1
        self.failed[drive] = kind
        self._working[i] = 0.0
        self._stuck[i] = self.last_u[i] if kind == "stuck" else 0.0
        unit = self.drive_units[i]
        word = "force" if unit == "N" else "torque"
        what = f"{word} drops to zero" if kind == "zero" else f"{word} stuck at {self._stuck[i]:.2f} {unit}"
        ev = PlantEvent(self.time, "fault", f"fault: drive{drive} fails ({kind}): {what}", drive=drive, fault=kind)
        self.events.append(ev)
        return ev

    def set_payload(self, payload: float) -> PlantEvent:
        """The payload at the platform becomes ``payload`` [kg] (replacing the compiled one)."""
        payload = float(payload)
        if not (np.isfinite(payload) and payload >= 0.0):
            raise ParameterError(f"payload must be a mass >= 0 kg, got {payload!r}")
        base = self._platform_mass - self._payload0
        self.model.body_mass[self._platform_body] = base + payload
        ev = PlantEvent(self.time, "payload", f"payload becomes {payload:g} kg")
        self.events.append(ev)
        return ev
