"""The GPC core (controllers.gpc) against independent computations on random systems.

Tolerances: prediction matrices 1e-12 relative to brute-force simulation; criterion 1e-8
relative to a backward Riccati recursion (finite-horizon LQ) and to the normal equations;
minimum-norm solution 1e-9 relative to numpy's SVD-based lstsq.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from sliding_star.controllers.gpc import prediction_matrices, solve_criterion, zoh_discretize
from sliding_star.errors import ParameterError


def random_system(rng, nx, nu, ny, radius):
    a = rng.standard_normal((nx, nx))
    a *= radius / max(abs(np.linalg.eigvals(a)))
    return a, rng.standard_normal((nx, nu)), rng.standard_normal((ny, nx))


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.parametrize("seed", range(5))
def test_prediction_matrices_match_simulation(seed):
    rng = np.random.default_rng(seed)
    nx, nu, ny, n = 2 + seed, 1 + seed % 3, 1 + seed % 2, 3 + 4 * seed
    a, b, c = random_system(rng, nx, nu, ny, radius=1.1)
    f, g = prediction_matrices(a, b, c, n)
    assert f.shape == (n * ny, nx) and g.shape == (n * ny, n * nu)
    x0, u = rng.standard_normal(nx), rng.standard_normal((n, nu))
    x, ys = x0.copy(), []
    for j in range(n):  # brute force: simulate (10)
        x = a @ x + b @ u[j]
        ys.append(c @ x)
    ys = np.concatenate(ys)
    assert rel(f @ x0 + g @ u.reshape(-1), ys) < 1e-12
    # column by column as well: G is the impulse response, F the free response
    for j in range(n):
        e = np.zeros((n, nu))
        e[j, 0] = 1.0
        x, col = np.zeros(nx), []
        for i in range(n):
            x = a @ x + b @ e[i]
            col.append(c @ x)
        col = np.concatenate(col)
        assert np.linalg.norm(g[:, j * nu] - col) <= 1e-12 * np.linalg.norm(col)


def riccati_lq(a, b, q, r, n, x0):
    """Finite-horizon LQ: min sum_{j=1}^{N} x_j' Q x_j + sum_{j=0}^{N-1} u_j' R u_j."""
    p = q.copy()
    gains = []
    for _ in range(n):
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        p = q + a.T @ p @ (a - b @ k)
        gains.append(k)
    gains.reverse()
    x, us = x0.copy(), []
    for k in gains:
        u = -k @ x
        us.append(u)
        x = a @ x + b @ u
    return np.concatenate(us)


@pytest.mark.parametrize("seed,radius", [(0, 0.8), (1, 1.0), (2, 1.3), (3, 1.6), (4, 1.05)])
def test_criterion_equals_riccati_lq(seed, radius):
    rng = np.random.default_rng(100 + seed)
    nx, nu, ny, n = 4, 2, 2, 12
    a, b, c = random_system(rng, nx, nu, ny, radius)
    qy, qu = rng.uniform(0.5, 2.0, ny), rng.uniform(0.1, 1.0, nu)
    f, g = prediction_matrices(a, b, c, n)
    x0 = rng.standard_normal(nx)
    u = solve_criterion(f, g, x0, np.zeros((n, ny)), qy, qu, 0, n)
    u_lq = riccati_lq(a, b, c.T @ np.diag(qy**2) @ c, np.diag(qu**2), n, x0)
    assert rel(u, u_lq) < 1e-8


@pytest.mark.parametrize("seed", range(4))
def test_criterion_with_insensitivity_and_control_horizon_equals_normal_equations(seed):
    rng = np.random.default_rng(200 + seed)
    nx, nu, ny, n, n_o, n_u = 4, 2, 2, 15, 3 + seed, 4 + seed
    a, b, c = random_system(rng, nx, nu, ny, 1.2)
    f, g = prediction_matrices(a, b, c, n)
    x0, w = rng.standard_normal(nx), rng.standard_normal((n, ny))
    qy = rng.uniform(0.5, 2.0, (n, ny))  # per-step weights
    qu = rng.uniform(0.1, 1.0, nu)
    u = solve_criterion(f, g, x0, w, qy, qu, n_o, n_u)
    # independent: explicit hold matrix, row selection and normal equations
    hold = np.zeros((n * nu, n_u * nu))
    for j in range(n):
        jj = min(j, n_u - 1)
        hold[j * nu : (j + 1) * nu, jj * nu : (jj + 1) * nu] = np.eye(nu)
    sel = slice(n_o * ny, n * ny)
    wy = np.diag(qy.reshape(-1)[sel] ** 2)
    gh = (g @ hold)[sel]
    lhs = gh.T @ wy @ gh + np.diag(np.tile(qu**2, n_u))
    v = np.linalg.solve(lhs, gh.T @ wy @ (w.reshape(-1)[sel] - f[sel] @ x0))
    assert rel(u, hold @ v) < 1e-8
    assert np.allclose(u.reshape(n, nu)[n_u:], u.reshape(n, nu)[n_u - 1])


@pytest.mark.parametrize("seed", range(4))
def test_redundant_inputs_without_input_penalty_give_minimum_norm(seed):
    rng = np.random.default_rng(300 + seed)
    nx, ny, n = 4, 3, 8  # more outputs than input directions: a real least-squares problem
    a, b2, c = random_system(rng, nx, 2, ny, 1.1)
    t = rng.standard_normal((2, 3))  # three redundant inputs acting through two directions
    b = b2 @ t
    f, g = prediction_matrices(a, b, c, n)
    x0, w = rng.standard_normal(nx), rng.standard_normal((n, ny))
    u = solve_criterion(f, g, x0, w, 1.0, 0.0, 0, n)
    ref = np.linalg.lstsq(g, w.reshape(-1) - f @ x0, rcond=None)[0]  # SVD minimum-norm
    assert rel(u, ref) < 1e-9
    null = sla.null_space(t)  # the inputs' null direction: the solution has no part in it
    assert np.max(np.abs(u.reshape(n, 3) @ null)) < 1e-9 * np.linalg.norm(u)
    # and it really minimises the criterion: the tracking residual equals lstsq's
    assert np.linalg.norm(f @ x0 + g @ u - w.reshape(-1)) == pytest.approx(
        np.linalg.norm(f @ x0 + g @ ref - w.reshape(-1)), rel=1e-9
    )


def test_zoh_discretization_is_exact():
    # double integrator: A = [[1, Ts], [0, 1]], B = [Ts^2/2, Ts]
    ts = 0.002
    a, b = zoh_discretize([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], ts)
    assert np.allclose(a, [[1, ts], [0, 1]], rtol=0, atol=1e-15)
    assert np.allclose(b, [[ts**2 / 2], [ts]], rtol=1e-13, atol=0)
    # first-order lag x' = -x/tau + u/tau
    tau = 0.01
    a, b = zoh_discretize([[-1 / tau]], [[1 / tau]], ts)
    assert a[0, 0] == pytest.approx(np.exp(-ts / tau), rel=1e-14)
    assert b[0, 0] == pytest.approx(1 - np.exp(-ts / tau), rel=1e-13)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(n_o=-1), r"N_o .* \[0, N-1\] = \[0, 5\]"),
        (dict(n_o=6), r"N_o .* \[0, N-1\] = \[0, 5\]"),
        (dict(n_u=0), r"N_u .* \[1, N\] = \[1, 6\]"),
        (dict(n_u=7), r"N_u .* \[1, N\] = \[1, 6\]"),
        (dict(qy=-1.0), r"qy .*\[0, inf\)"),
        (dict(qu=np.array([1.0, -0.1])), r"qu .*\[0, inf\)"),
        (dict(qu=np.nan), r"qu .*\[0, inf\)"),
    ],
)
def test_invalid_parameters_raise_one_clear_error(kw, match):
    a, b, c = random_system(np.random.default_rng(0), 3, 2, 2, 1.0)
    f, g = prediction_matrices(a, b, c, 6)
    args = dict(qy=1.0, qu=0.1, n_o=0, n_u=6) | kw
    with pytest.raises(ParameterError, match=match) as info:
        solve_criterion(f, g, np.zeros(3), np.zeros((6, 2)), args["qy"], args["qu"], args["n_o"], args["n_u"])
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("n", [0, -3, 2.5])
def test_invalid_prediction_horizon(n):
    with pytest.raises(ParameterError, match=r"horizon N must be an integer >= 1"):
        prediction_matrices(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), n)
