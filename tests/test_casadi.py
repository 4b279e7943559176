"""The CasADi export of the reduced model (5) and the distribution (6) against the numeric
model (``RobotModel``) at 200 random states, and its derivatives against central differences."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

casadi = pytest.importorskip("casadi", reason="optional extra: pip install -e '.[casadi]'")

from sliding_star.scenarios import api  # noqa: E402
from sliding_star.model.casadi_model import CasadiModel  # noqa: E402  (after the skip: needs casadi)
from sliding_star.errors import WorkspaceError  # noqa: E402
from sliding_star.model.closed_form import RobotModel  # noqa: E402

TOL = 1e-12  # relative, on each function's largest entry


def _states(model: RobotModel, n: int, seed: int = 0):
    """n random states: y in the usable workspace, |y'| <= 1 m/s, |u| <= 150 N, |F| <= 50 N."""
    rng = np.random.default_rng(seed)
    while n:
        y = rng.uniform(-0.12, 0.12, 2)
        try:
            model.check_workspace(y)
        except WorkspaceError:
            continue
        n -= 1
        yield y, rng.uniform(-1.0, 1.0, 2), rng.uniform(-150.0, 150.0, 3), rng.uniform(-50.0, 50.0, 2)


def _rel(numeric, symbolic) -> float:
    a, b = np.asarray(numeric, dtype=float), CasadiModel.numbers(symbolic)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))


@pytest.fixture(scope="module")
def models():
    model = RobotModel.from_mjcf()
    return model, CasadiModel(model)


def test_casadi_model_equals_the_numeric_model_at_200_states(models):
    model, cm = models
    worst: dict[str, float] = {}
    for y, yd, u, force in _states(model, 200):
        f, g = model.dynamics(y, yd)
        fc, gc = cm.reduced(y, yd)
        errors = {"f (5)": _rel(f, fc), "g (5)": _rel(g, gc),
                  "acceleration (4)-(5)": _rel(model.acceleration(y, yd, u), cm.acceleration(y, yd, u)),
                  "distribution (6)": _rel(model.distribute(y, force), cm.distribution(y, force)),
                  "F_g (4)": _rel(model.gravity_force(y), cm.gravity_force(y)),
                  "R^T M R (3)": _rel(model.reduced_mass(y), cm.reduced_mass(y)),
                  "J": _rel(model.drive_jacobian(y), cm.drive_jacobian(y))}
        for k, v in errors.items():
            worst[k] = max(worst.get(k, 0.0), v)
    print("worst relative difference at 200 states:", {k: f"{v:.1e}" for k, v in worst.items()})
    assert max(worst.values()) <= TOL, worst


def test_casadi_jacobian_matches_central_differences(models):
    """d(y'')/d(y, y', u) by CasADi's AD against central differences of the numeric model
    (step 1e-6: truncation and rounding leave ~1e-7 relative)."""
    model, cm = models
    x = casadi.SX.sym("x", 7)  # (y, y', u)
    jac = casadi.Function("acceleration_jacobian", [x], [casadi.jacobian(cm.acceleration(x[:2], x[2:4], x[4:]), x)])
    for y, yd, u, _ in _states(model, 10, seed=1):
        x0 = np.concatenate([y, yd, u])
        h = 1e-6 * np.maximum(1.0, np.abs(x0)) * np.r_[0.1, 0.1, 1, 1, 1, 1, 1]
        fd = np.empty((2, 7))
        for j in range(7):
            dx = np.zeros(7)
            dx[j] = h[j]
            plus, minus = x0 + dx, x0 - dx
            fd[:, j] = (model.acceleration(plus[:2], plus[2:4], plus[4:]) -
                        model.acceleration(minus[:2], minus[2:4], minus[4:])) / (2 * h[j])
        ad = np.array(jac(x0))
        assert np.allclose(ad, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_dompc_example_minimises_the_gpc_cost():
    """The do-mpc NMPC example (optional extra do-mpc) on (5) with the full-action GPC's cost
    tracks like gpc-full: first 0.1 s of the test trajectory, RMS within 2 %, every IPOPT solve
    converged, forces within 0.5 N of gpc-full's."""
    pytest.importorskip("do_mpc", reason="optional extra: pip install -e '.[do-mpc]'")
    result = api.run(Path(__file__).parents[1] / "examples" / "dompc_nmpc.toml", duration=0.1)
    nmpc, gpc = result.metrics["dompc-nmpc"], result.metrics["gpc-full"]
    assert nmpc["status"] == "ok" and nmpc["diagnostics"]["ipopt_success"]["min"] == 1.0
    assert nmpc["rms_error_mm"] == pytest.approx(gpc["rms_error_mm"], rel=0.02)
    assert np.max(np.abs(result["dompc-nmpc"].force - result["gpc-full"].force)) < 0.5
