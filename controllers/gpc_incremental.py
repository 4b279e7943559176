"""GPC generating increments of control actions (registry name ``"gpc-incremental"``).

The integrator of (13) is put into the model, so the controller removes steady-state errors
(friction, unknown payload) by construction. Discretization: (13) is the continuous statement
"u = integral of ũ"; the plant, however, holds u constant over each period, so a literal ZOH
discretization of (13) (ũ held, u ramping) would not describe it. This implementation differences
the exact ZOH model (10) instead, which is the same integrator in discrete time:

    ΔX(k+1) = A ΔX(k) + B ũ(k),   ũ(k) = u(k) - u(k-1),  ΔX(k) = X(k) - X(k-1)

with the extended state of (15), X̃(k) = [y(k); ΔX(k)/Ts] = [y, ≈y', ≈y''] (6,), and

    X̃(k+1) = [[I, C A Ts], [0, A]] X̃(k) + [[C B], [B / Ts]] ũ(k),   y = [I 0] X̃      (14)

The state comes from measured positions only: ΔX(k)/Ts = [v(k), (v(k) - v(k-1))/Ts] with the
backward-difference velocity v(k) = (y(k) - y(k-1))/Ts, eq. (15). The control action is
accumulated, u(k) = u(k-1) + ũ(k), eq. (16), on the designed quantity: the resultant F
(mapped to drives by (6)) or, with ``design="drives"``, the drive forces beyond gravity
compensation. The input penalization qu weighs the increments ũ.

Measurement delay: compensated as in ``gpc_full`` (``delay``), on the model (14) with the
increments designed since the reading (the fast path builds (14) from (10) in closed form). Fast path as in ``gpc_full`` (closed-form Markov parameters of (14) from
``gpc.SecondOrderPredictor``); ``_control_reference`` keeps the straightforward route.
"""

from __future__ import annotations

import numpy as np

from controllers.base import register
from controllers.gpc_full import FullActionGPC, GPCConfig
from controllers.linearization import DEFAULT_EPSILON

__all__ = ["IncrementalGPC", "INCREMENTAL_QU"]

#: Default penalization of the increments ũ [1/N] (see docs/controllers.md for the sweep).
INCREMENTAL_QU = 3e-5


class IncrementalGPC(FullActionGPC):
    """Incremental GPC on model (13)-(16); configuration as ``GPCConfig`` (qu on increments)."""

    _C6 = np.hstack([np.eye(2), np.zeros((2, 4))])

    def __init__(self, config: GPCConfig | None = None) -> None:
        super().__init__(config if config is not None else GPCConfig(qu=INCREMENTAL_QU))

    def _reset_memory(self) -> None:
        self._action = np.zeros(self._nu)  # designed quantity at k-1 (F = 0: at rest, gravity held)

    _incremental = True

    def _control(self, y: np.ndarray, w: np.ndarray) -> np.ndarray:
        if not self.use_fast_path or self._reference_route():
            return self._control_reference(y, w)
        ts = self._ts
        hist = self._y_hist
        y0, y1 = y.tolist()
        # Backward differences from measured positions only, extended state (15).
        p = hist[0].tolist() if hist else (y0, y1)
        pp = hist[1].tolist() if len(hist) > 1 else p
        v0, v1 = (y0 - p[0]) / ts, (y1 - p[1]) / ts
        d2 = ((v0 - (p[0] - pp[0]) / ts) / ts, (v1 - (p[1] - pp[1]) / ts) / ts)
        fast = self._fast_prediction(y, v0, v1, d2, (y0, y1), (v0, v1))
        if fast is None:
            return self._control_reference(y, w)
        terms, free, h, h_sum = fast  # F̃ X̃(k) and the Markov parameters of (14)
        du = self._criterion.solve(h, h_sum, free.reshape(-1), w.reshape(-1))[: self._nu]  # (17)-(19)
        self._designed.append(du.copy())
        self._action = self._action + du  # u(k) = u(k-1) + ũ(k), eq. (16)
        if self.config.design == "drives":
            self._action = np.array(terms.project_range(*(float(a) for a in self._action)))
        return self._to_drives_fast(self._action, terms)

    def _extended(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ã (6, 6), B̃ (6, nu) of the incremental model (14) from A, B of (10)."""
        ts = self._ts
        a_t = np.zeros((6, 6))  # eq. (14)
        a_t[:2, :2] = np.eye(2)
        a_t[:2, 2:] = a[:2] * ts  # C A Ts
        a_t[2:, 2:] = a
        b_t = np.vstack([b[:2], b / ts])  # [C B; B / Ts]
        return a_t, b_t

    def _present_fast(self, a: np.ndarray, b: np.ndarray, d: tuple, y_f: tuple, d1: tuple) -> tuple:
        """(d2, y, d1) of ``markov`` at X̃(k) predicted from the delayed X̃(k-d) = [y, d1, d2] with
        the increments designed since (``_present_state``, model (14))."""
        x = self._present_state(*self._extended(a, b), np.array([*y_f, *d1, *d]))
        return (float(x[4]), float(x[5])), (float(x[0]), float(x[1])), (float(x[2]), float(x[3]))

    def _control_reference(self, y: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The straightforward route (see ``FullActionGPC._control_reference``)."""
        ts = self._ts
        v_k = self._velocity(y, 0)
        v_km1 = self._velocity(y, 1)
        a, b, terms = self._discrete_model(y, v_k)
        a_t, b_t = self._extended(a, b)  # eq. (14)
        x_t = np.concatenate([y, v_k, (v_k - v_km1) / ts])  # extended state (15)
        x_t = self._present_state(a_t, b_t, x_t)  # X̃(k) from an old reading, model (14)
        du = self._solve(a_t, b_t, self._C6, x_t, w)
        self._designed.append(du.copy())
        self._action = self._action + du  # u(k) = u(k-1) + ũ(k), eq. (16)
        if self.config.design == "drives":
            # Increments lie in range(J(y)) at the y they were designed for; as J turns with y
            # their sum gains a null-space (antagonistic) part that moves nothing: drop it.
            jac = terms[0]
            self._action = jac @ np.linalg.solve(jac.T @ jac, jac.T @ self._action)
        return self._to_drives(self._action, terms)


@register("gpc-incremental")
def make_gpc_incremental(
    n: int = 20,
    n_o: int = 0,
    n_u: int | None = None,
    qy: float = 1.0,
    qu: float = INCREMENTAL_QU,
    design: str = "force",
    eps: float = DEFAULT_EPSILON,
    fault_aware: bool = False,
    delay: int | None = None,
) -> IncrementalGPC:
    """Incremental GPC; parameters as in ``GPCConfig`` (qu weighs the increments; ``bounds`` is
    a full-action option only)."""
    return IncrementalGPC(GPCConfig(n=n, n_o=n_o, n_u=n_u, qy=qy, qu=qu, design=design, eps=eps,
                                    fault_aware=fault_aware, delay=delay))
