"""The square-root Riccati solver of criterion (17)-(19) against the stacked QR of (19).

``controllers.riccati.solve_criterion_riccati`` (Python reference) and ``sliding_star.controllers._riccati``
(the C header ``_riccati.h``, with its own Householder stages and with LAPACK dgeqrf) on 220
seeded random problems: nx 2..6, nu 1..3, ny 1..3, N 1..60, N_o in [0, N-1], N_u in [1, N],
stable and unstable A (spectral radius 0.5 ... 1.15), per-step weights (qy may be 0), and every
fourth problem the incremental model (14) of a sampled second-order model (nx = 6, ny = 2,
nu = 2 or 3, robot-like scales, qu = 3e-5). The reference is ``gpc.solve_criterion`` (held
moves) and one QR of the stacked system with the later columns dropped (zero moves).

Tolerances (relative): the whole sequence, ``||U - U_ref|| <= tol ||U_ref||``; the first move,
``||u(k) - u_ref(k)|| <= tol max(||u_ref(k)||, 1e-3 ||U_ref||)``, with ``tol = 1e-9`` or, for a
problem more sensitive than that, 100 times its least-squares perturbation bound
``eps (kappa + kappa^2 ||res|| / (||S|| ||V||))`` (S, V, res: the stacked system (19), its
solution and residual; kappa = cond(S)), the accuracy any backward-stable solver, the stacked QR
included, can promise. The test counts those problems and requires them to be few (robot-scale
incremental models with qu = 3e-5 and large N_o reach kappa ~ 3e4; one measured 2e-9 between
the two methods while both were within 2.3e-9 of the solution computed in 80-bit arithmetic).
The bound is computed only where the plain tolerance is exceeded (the same test, fewer SVDs).
The first-move floor: a first move that is a vanishing part of the sequence (large N_o, stable A:
u(k) barely reaches the penalised outputs) is determined only to about eps ||U|| by either
method (the stacked QR and the recursion both missed such a u(k) by up to 2e-7 of its own size
against 80-bit arithmetic). Measured worst at the plain tolerance: about 1e-10.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from sliding_star.controllers.gpc import prediction_matrices, solve_criterion, zoh_discretize
from sliding_star.controllers import riccati
from sliding_star.errors import NumericalError, ParameterError

_riccati = pytest.importorskip("sliding_star.controllers._riccati", reason="the C extension is not built (pip install -e .)")

def solve_criterion_riccati(*args, **kw):
    """The numpy recursion (``backend="reference"``; the public function runs the C by default)."""
    return riccati.solve_criterion_riccati(*args, **kw, backend="reference")


PROBLEMS = 220
TOL = 1e-9
FIRST_FLOOR = 1e-3  # a first move below 1e-3 ||U|| is compared at 1e-9 * 1e-3 ||U||
SOLVERS = [solve_criterion_riccati, _riccati.solve]  # both must raise alike on bad input


def random_model(rng):
    """A random (A, B, C) with spectral radius in [0.5, 1.15] (stable and unstable)."""
    nx, nu, ny = int(rng.integers(2, 7)), int(rng.integers(1, 4)), int(rng.integers(1, 4))
    a = rng.standard_normal((nx, nx))
    a *= rng.uniform(0.5, 1.15) / max(abs(np.linalg.eigvals(a)))
    return a, rng.standard_normal((nx, nu)), rng.standard_normal((ny, nx))


def incremental_model(rng):
    """Model (14) of the ZOH model (10) of X' = [[0, I], [0, A2]] X + [[0], [Bg]] u, Ts = 2 ms."""
    ts, nu = 2e-3, int(rng.integers(2, 4))
    a_c = np.zeros((4, 4))
    a_c[:2, 2:] = np.eye(2)
    a_c[2:, 2:] = rng.uniform(-30.0, 30.0, (2, 2))  # velocity matrix A2 [1/s], stable or not
    b_c = np.zeros((4, nu))
    b_c[2:] = rng.uniform(-2.0, 2.0, (2, nu))  # Bg [1/kg]
    a, b = zoh_discretize(a_c, b_c, ts)
    a_t = np.zeros((6, 6))  # eq. (14)
    a_t[:2, :2] = np.eye(2)
    a_t[:2, 2:] = a[:2] * ts
    a_t[2:, 2:] = a
    b_t = np.vstack([b[:2], b / ts])
    return a_t, b_t, np.hstack([np.eye(2), np.zeros((2, 4))])


def random_problem(rng, incremental):
    a, b, c = incremental_model(rng) if incremental else random_model(rng)
    nx, nu, ny = a.shape[0], b.shape[1], c.shape[0]
    n = int(rng.integers(1, 61))
    n_o, n_u = int(rng.integers(0, n)), int(rng.integers(1, n + 1))
    if incremental:  # state [y, ~y', ~y''] [m, m/s, m/s^2], targets near y, qu on increments [1/N]
        x = np.concatenate([rng.uniform(-0.1, 0.1, 2), rng.uniform(-0.2, 0.2, 2), rng.uniform(-2.0, 2.0, 2)])
        w = x[:2] + rng.uniform(-0.01, 0.01, (n, 2))
        qy, qu = rng.uniform(0.5, 2.0, (n, ny)), 3e-5 * rng.uniform(0.5, 2.0, (n_u, nu))
    else:
        x, w = rng.standard_normal(nx), rng.standard_normal((n, ny))
        qy, qu = rng.uniform(0.0, 2.0, (n, ny)), rng.uniform(0.05, 1.0, (n_u, nu))
    return a, b, c, x, w, qy, qu, n_o, n_u


def stacked_reference(a, b, c, x, w, qy, qu, n_o, n_u, tail):
    """The stacked QR of (19): held moves by solve_criterion, zero moves by dropping the
    columns of the moves beyond N_u."""
    f, g = prediction_matrices(a, b, c, w.shape[0])
    if tail == "hold":
        return solve_criterion(f, g, x, w, qy, qu, n_o, n_u)
    ny, nu = c.shape[0], b.shape[1]
    r0 = n_o * ny
    qyv = qy.reshape(-1)[r0:]
    stacked = np.vstack([qyv[:, None] * g[r0:, : n_u * nu], np.diag(qu.reshape(-1))])  # eq. (19)
    rhs = np.concatenate([qyv * (w.reshape(-1)[r0:] - f[r0:] @ x), np.zeros(n_u * nu)])
    # Full column rank (qu > 0): one QR of [S | rhs], its last column is Q^T rhs.
    r = sla.qr(np.column_stack([stacked, rhs]), mode="r", check_finite=False)[0]
    cols = n_u * nu
    v = sla.solve_triangular(r[:cols, :cols], r[:cols, cols], check_finite=False)
    return np.concatenate([v, np.zeros((w.shape[0] - n_u) * nu)])


def stacked_system(a, b, c, x, w, qy, qu, n_o, n_u, tail):
    """The stacked matrix S and right-hand side of (19) (held moves: summed last columns)."""
    f, g = prediction_matrices(a, b, c, w.shape[0])
    n, ny, nu = w.shape[0], c.shape[0], b.shape[1]
    r0 = n_o * ny
    gs = g[r0:, : n_u * nu].copy()
    if tail == "hold" and n_u < n:
        gs[:, (n_u - 1) * nu :] = g[r0:, (n_u - 1) * nu :].reshape(-1, n - n_u + 1, nu).sum(axis=1)
    qyv = qy.reshape(-1)[r0:]
    s = np.vstack([qyv[:, None] * gs, np.diag(qu.reshape(-1))])
    return s, np.concatenate([qyv * (w.reshape(-1)[r0:] - f[r0:] @ x), np.zeros(n_u * nu)])


def tolerance(args, tail, u_ref):
    """max(TOL, 100 x the least-squares perturbation bound of the problem), see the docstring."""
    s, rhs = stacked_system(*args, tail)
    v = u_ref[: s.shape[1]]
    sv = np.linalg.svd(s, compute_uv=False)
    kappa = sv[0] / sv[-1]
    res = np.linalg.norm(s @ v - rhs)
    return max(TOL, 100 * np.finfo(float).eps * (kappa + kappa**2 * res / (sv[0] * np.linalg.norm(v))))


def errors(u, u_ref, nu):
    """(sequence error, first-move error), relative as in the module docstring."""
    size = np.linalg.norm(u_ref)
    first = np.linalg.norm(u[:nu] - u_ref[:nu]) / max(np.linalg.norm(u_ref[:nu]), FIRST_FLOOR * size)
    return np.linalg.norm(u - u_ref) / size, first


def solvers(args, tail):
    """Every implementation of the recursion on one problem: name -> U (N*nu,)."""
    return {
        "python": solve_criterion_riccati(*args, tail=tail),
        "c": _riccati.solve(*args, tail=tail),
        "c-lapack": _riccati.solve(*args, tail=tail, qr="lapack"),
    }


def test_riccati_equals_stacked_qr_on_random_problems():
    rng = np.random.default_rng(20240917)
    worst: dict[tuple[str, str], tuple[float, float]] = {}
    kinds = {"incremental": 0, "unstable": 0, "n_o>0": 0, "n_u<n": 0}
    sensitive = 0  # comparisons that needed their perturbation bound rather than TOL
    for k in range(PROBLEMS):
        args = random_problem(rng, incremental=k % 4 == 3)
        a, b, _, _, w, _, _, n_o, n_u = args
        nu = b.shape[1]
        kinds["incremental"] += k % 4 == 3
        kinds["unstable"] += max(abs(np.linalg.eigvals(a))) > 1.0
        kinds["n_o>0"] += n_o > 0
        kinds["n_u<n"] += n_u < w.shape[0]
        for tail in ("hold", "zero"):
            u_ref = stacked_reference(*args, tail)
            found = solvers(args, tail)
            errs = {name: errors(u, u_ref, nu) for name, u in found.items()}
            errs["c vs python"] = errors(found["c"], found["python"], nu)  # C against its reference
            tol = TOL
            if max(max(e) for e in errs.values()) > TOL:  # the bound is only needed then (an SVD)
                tol = tolerance(args, tail, u_ref)
                sensitive += tol > TOL
            for name, (e_seq, e_first) in errs.items():
                assert e_seq <= tol and e_first <= tol, (k, tail, name, e_seq, e_first, tol)
                if tol == TOL:
                    old = worst.get((name, tail), (0.0, 0.0))
                    worst[(name, tail)] = (max(old[0], e_seq), max(old[1], e_first))
            # u(k) alone (no forward pass) is the first move of the sequence, to the last bit.
            np.testing.assert_array_equal(solve_criterion_riccati(*args, tail=tail, first_only=True), found["python"][:nu])
            np.testing.assert_array_equal(_riccati.solve(*args, tail=tail, first_only=True), found["c"][:nu])
            if tail == "zero":
                assert not np.any(found["c"][n_u * nu :]) and not np.any(found["python"][n_u * nu :])
    # The draw covers what it must (a broken generator would make the comparison vacuous).
    assert kinds["incremental"] == PROBLEMS // 4 and min(kinds.values()) >= 40, kinds
    assert sensitive <= 4, sensitive  # nearly all at the plain 1e-9
    print(f"{sensitive} of {2 * PROBLEMS} compared at their perturbation bound; worst at 1e-9 (sequence, first move):", {f"{n}/{t}": f"{e[0]:.1e}, {e[1]:.1e}"
                                                          for (n, t), e in worst.items()})


def test_robot_scale_incremental_model_at_long_horizon():
    """N = N_u = 160 on model (14): the stacked QR (480 columns) and the recursion agree."""
    rng = np.random.default_rng(7)
    a, b, c = incremental_model(rng)
    n = 160
    x = np.array([0.02, -0.01, 0.05, 0.0, 0.5, -0.3])
    w = np.column_stack([np.linspace(0.02, 0.05, n), np.full(n, -0.01)])
    args = (a, b, c, x, w, 1.0, 3e-5, 0, n)
    u_ref = stacked_reference(*args, "hold")
    for name, u in solvers(args, "hold").items():
        e_seq, e_first = errors(u, u_ref, b.shape[1])
        assert e_seq <= TOL and e_first <= TOL, (name, e_seq, e_first)


def test_held_tail_is_the_augmented_state():
    """With N_u = 1 every move equals u(k): the held criterion is a one-variable least squares
    whose normal equation is solved here directly (an independent computation)."""
    rng = np.random.default_rng(3)
    a, b, c = random_model(rng)
    nx, nu, ny = a.shape[0], b.shape[1], c.shape[0]
    n, n_o = 12, 3
    x, w = rng.standard_normal(nx), rng.standard_normal((n, ny))
    qy, qu = rng.uniform(0.5, 1.5, ny), rng.uniform(0.2, 1.0, nu)
    # y_j = C A^j x + C (A^(j-1) + ... + I) B u: stack the penalised rows j = N_o+1 ... N.
    rows, rhs, p, s = [], [], np.eye(nx), np.zeros((nx, nx))
    for j in range(1, n + 1):
        s = s + p  # I + A + ... + A^(j-1)
        p = p @ a
        if j > n_o:
            rows.append(qy[:, None] * (c @ s @ b))
            rhs.append(qy * (w[j - 1] - c @ p @ x))
    m = np.vstack(rows)
    u = np.linalg.solve(m.T @ m + np.diag(qu**2), m.T @ np.concatenate(rhs))
    for name, got in solvers((a, b, c, x, w, qy, qu, n_o, 1), "hold").items():
        np.testing.assert_allclose(got.reshape(n, nu), np.tile(u, (n, 1)), rtol=1e-10, err_msg=name)


@pytest.mark.parametrize("solver", SOLVERS, ids=["python", "c"])
@pytest.mark.parametrize(
    "change,match",
    [
        ({"qu": 0.0}, r"qu must be > 0"),
        ({"qu": np.array([1.0, 0.0])}, r"qu must be > 0"),
        ({"qu": -1.0}, r"qu must be finite and >= 0"),
        ({"qy": np.nan}, r"qy must be finite and >= 0"),
        ({"qy": np.ones(3)}, r"qy must be a scalar"),
        ({"n_o": 5}, r"N_o must be an integer in \[0, N-1\]"),
        ({"n_u": 0}, r"N_u must be an integer in \[1, N\]"),
        ({"n_u": 6}, r"N_u must be an integer in \[1, N\]"),
        ({"tail": "free"}, r"tail must be one of"),
        ({"a": np.full((2, 2), np.nan)}, r"A must be finite"),
        ({"x": np.ones(3)}, r"need A \(nx, nx\)"),
        ({"w": np.ones((5, 3))}, r"w must have shape"),
    ],
)
def test_bad_input_is_a_parameter_error(solver, change, match):
    kwargs = dict(a=np.eye(2), b=np.eye(2), c=np.eye(2), x=np.zeros(2), w=np.ones((5, 2)), qy=1.0, qu=1.0,
                  n_o=0, n_u=5, tail="hold")
    kwargs.update(change)
    with pytest.raises(ParameterError, match=match):
        solver(**kwargs)


@pytest.mark.parametrize("solver", SOLVERS, ids=["python", "c"])
def test_overflowing_model_is_a_numerical_error(solver):
    """A = 1e7 I over N = 60 steps: the cost-to-go reaches 1e420, never a silent NaN."""
    with pytest.raises(NumericalError, match="overflowed"):
        solver(1e7 * np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.ones(2), np.ones(60), 1.0, 1.0, 0, 60)


def test_rank_deficient_case_stays_with_the_stacked_qr():
    """Redundant inputs (B with two equal columns) and qu = 0: the recursion refuses, the stacked
    QR gives the minimum-norm solution, whose two inputs are equal."""
    a = np.array([[1.0, 0.1], [0.0, 1.0]])
    b = np.array([[0.0, 0.0], [0.1, 0.1]])
    c = np.array([[1.0, 0.0]])
    w = np.ones((8, 1))
    with pytest.raises(ParameterError, match="stacked QR"):
        solve_criterion_riccati(a, b, c, np.zeros(2), w, 1.0, 0.0, 0, 8)
    u = solve_criterion(*prediction_matrices(a, b, c, 8), np.zeros(2), w, 1.0, 0.0, 0, 8).reshape(8, 2)
    np.testing.assert_allclose(u[:, 0], u[:, 1], rtol=1e-9, atol=1e-9 * abs(u).max())


def test_public_solver_runs_the_compiled_recursion():
    """``solve_criterion_riccati`` with the default backend is the C recursion (``_riccati.solve``):
    bit for bit; ``backend="reference"`` the numpy one, equal to 1e-12 on a robot-like problem."""
    rng = np.random.default_rng(11)
    a = np.eye(4) + 0.01 * rng.standard_normal((4, 4))
    b, c = 0.01 * rng.standard_normal((4, 2)), np.hstack([np.eye(2), np.zeros((2, 2))])
    x, w = rng.standard_normal(4), rng.standard_normal((20, 2))
    args = (a, b, c, x, w, 1.0, 1e-3, 0, 8)
    fast = riccati.solve_criterion_riccati(*args)
    np.testing.assert_array_equal(fast, _riccati.solve(*args))
    ref = riccati.solve_criterion_riccati(*args, backend="reference")
    assert np.abs(fast - ref).max() <= 1e-12 * np.abs(ref).max()
    with pytest.raises(ParameterError, match="backend must be one of"):
        riccati.solve_criterion_riccati(*args, backend="numba")
