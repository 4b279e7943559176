"""The exported C step (``sliding-star export-c``) against the in-process step and a peer's generated solver.

``python -m benchmarks.bench_export`` exports, in one run, gpc-full, gpc-incremental and psd-ff of
``paper_experiment``, the bounded gpc-full of ``saturation``, gpc-incremental of ``star4`` and
gpc-full and psd-ff of ``rotary_platform``, and gpc-incremental, gpc-full and psd-ff of a user's
own file (``examples/own_robot/rr3.toml``) (the last six on the model generated from their MJCF;
``--steps`` steps of lockstep data each, default 1000), and for each prints:

* the C-against-Python deviation over the whole run (largest |u_C - u_Python| over the largest
  |u_Python|: the lockstep harness on ``inputs.csv`` against ``expected.csv``);
* the C step's time per step: the harness built with ``cc -std=c99 -O2``, the recorded sequence
  replayed ``--repeats`` times (default 20), the fastest pass's mean;
* the in-process step's time per step: the Python controller's ``control`` (on the compiled
  kernel where it is built) in the recorded closed loop, median.

The peers, on a problem of the bounded GPC's sizes: the linearized model (10) of the robot at
home (4 states, the 3 drive forces as inputs, Ts = 2 ms), N = 20 moves, the forces within
+-150 N, the position weighed as the GPC weighs it (qy^2) and the forces by qu^2, driven over the
saturation run's reference windows (the state x0 from the reference, its window the target):

* CVXPYgen (``cvxpygen``, the ``bench`` extra; needs ``cmake``): the criterion as a CVXPY problem
  with the parameters x0 and the window, its generated embedded C (OSQP, default settings) built
  with CMake (Release) and a small main; µs per solve (fastest pass) and iterations per solve;
* TinyMPC (``tinympc``, installed apart with ``pip install --no-deps tinympc``: its metadata pins
  scipy < 1.12, which the project's numpy 2 excludes; needs a C++ compiler): ``TinyMPC.codegen``'s
  generated C++ (Eigen) built with ``-O2`` (the line its solve prints per call removed), the same
  main; µs per solve and ADMM iterations per solve.

Both solve a fixed linear model at their default tolerances and do not linearize, so their time
is the solver's alone; the C step's includes the model, its linearization and discretization.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy loads BLAS

import argparse
import contextlib
from importlib import metadata
import io
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

if __package__ in (None, ""):  # python benchmarks/bench_export.py
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from sliding_star.controllers import gpc
from sliding_star.model.closed_form import RobotModel
from sliding_star.scenarios import config, export_c

try:
    import cvxpy
    import cvxpygen.cpg as cpg
except ImportError:  # optional peer (the bench extra)
    cvxpy = cpg = None
try:
    import tinympc
except ImportError:  # optional peer: pip install --no-deps tinympc (its metadata pins scipy < 1.12)
    tinympc = None

CASES = [("paper_experiment", "gpc-full"), ("paper_experiment", "gpc-incremental"), ("paper_experiment", "psd-ff"),
         ("saturation", "gpc-bounded"), ("star4", "gpc-incremental"), ("rotary_platform", "gpc-full"),
         ("rotary_platform", "psd-ff")]
#: A user's own MJCF from its scenario file (the template 3-RR, its tool site the output).
RR3 = str(Path(__file__).resolve().parents[1] / "examples" / "own_robot" / "rr3.toml")
CASES += [(RR3, "gpc-incremental"), (RR3, "gpc-full"), (RR3, "psd-ff")]
#: The peer's problem: N moves, the force box [N], the weights of the bounded GPC of ``saturation``.
PEER_N, PEER_LIMIT, PEER_QY, PEER_QU = 20, 150.0, 1.0, 3e-7

CPG_MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "cpg_workspace.h"
#include "cpg_solve.h"

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char *argv[]) {
    enum { NX = 4, N = %(N)d, W = NX + 2 * N, MAXROWS = 100000 };
    static double rows[MAXROWS][W];
    FILE *f = fopen(argv[1], "r");
    int passes = atoi(argv[2]), n = 0, pass, k, i;
    double best = 1e300, iters = 0.0;
    while (n < MAXROWS && fscanf(f, "%%lf", &rows[n][0]) == 1) {
        for (i = 1; i < W; i++) if (fscanf(f, "%%lf", &rows[n][i]) != 1) return 2;
        n++;
    }
    fclose(f);
    for (pass = 0; pass < passes; pass++) {
        long total = 0;
        double t0 = now(), t;
        for (k = 0; k < n; k++) {
            for (i = 0; i < NX; i++) cpg_update_x0(i, rows[k][i]);
            for (i = 0; i < 2 * N; i++) cpg_update_ref(i, rows[k][NX + i]); /* (2, N), column-major */
            cpg_solve();
            total += CPG_Result.info->iter;
        }
        t = (now() - t0) / n;
        if (t < best) best = t;
        iters = (double)total / n;
    }
    printf("%%.3f %%.2f\n", best * 1e6, iters);
    return 0;
}
"""

PEER_MAIN = r"""
#include <chrono>
#include <cstdio>
#include <fstream>
#include <vector>
#include <tinympc/tiny_api.hpp>
#include <tinympc/tiny_data.hpp>

int main(int argc, char **argv) {
    std::ifstream in(argv[1]);
    int passes = std::atoi(argv[2]), nx = 4, n = %(N)d;
    std::vector<std::vector<double>> rows;
    for (std::vector<double> row(nx + 2 * n); in >> row[0];) {
        for (int i = 1; i < nx + 2 * n; i++) in >> row[i];
        rows.push_back(row);
    }
    double best = 1e300, iters = 0.0;
    for (int pass = 0; pass < passes; pass++) {
        long total_iter = 0;
        auto t0 = std::chrono::steady_clock::now();
        for (const auto &row : rows) {
            tinyVector x0(nx);
            for (int i = 0; i < nx; i++) x0(i) = row[i];
            tinyMatrix xref = tinyMatrix::Zero(nx, n + 1);
            for (int j = 0; j < n; j++) xref(0, j + 1) = row[nx + 2 * j], xref(1, j + 1) = row[nx + 2 * j + 1];
            tiny_set_x0(&tiny_solver, x0);
            tiny_set_x_ref(&tiny_solver, xref);
            tiny_solve(&tiny_solver);
            total_iter += tiny_solver.solution->iter;
        }
        double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / rows.size();
        if (t < best) best = t;
        iters = (double)total_iter / rows.size();
    }
    std::printf("%%.3f %%.2f\n", best * 1e6, iters);
    return 0;
}
"""


def _peer_problem() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A, B of the model (10) at home at rest (drive forces as inputs), Q, R of the GPC's weights."""
    model = RobotModel.from_mjcf()
    y = np.zeros(2)
    _, g = model.dynamics(y, np.zeros(2))
    jac = model.drive_jacobian(y)
    a_c = np.zeros((4, 4))
    a_c[:2, 2:] = np.eye(2)
    b_c = np.zeros((4, 3))
    b_c[2:] = g @ jac.T  # eq. (4)-(5): the drive forces beyond gravity compensation
    a, b = gpc.zoh_discretize(a_c, b_c, 0.002)
    q = np.diag([PEER_QY**2, PEER_QY**2, 0.0, 0.0])
    r = np.eye(3) * PEER_QU**2
    return a, b, q, r


def _peer_rows(inputs: Path, ts: float) -> str:
    """x0 (the reference at k with its difference velocity) and the window, per step, as text."""
    data = np.loadtxt(inputs, delimiter=",", skiprows=1)
    w = data[:, 5:5 + 2 * PEER_N]
    x0 = np.column_stack([w[:, 0:2], (w[:, 2:4] - w[:, 0:2]) / ts])
    return "\n".join(" ".join(repr(v) for v in row) for row in np.hstack([x0, w]).tolist())


def peer_cvxpygen(inputs: Path, repeats: int) -> dict:
    """CVXPYgen's generated C (OSQP, embedded, no allocation) on the bounded GPC's criterion: µs per
    solve and iterations (or why not)."""
    if cpg is None or shutil.which("cmake") is None:
        return {"skipped": "cvxpygen not installed (the bench extra)" if cpg is None else "no cmake"}
    a, b, _, _ = _peer_problem()
    x = cvxpy.Variable((4, PEER_N + 1))
    u = cvxpy.Variable((3, PEER_N))
    x0 = cvxpy.Parameter(4, name="x0")
    ref = cvxpy.Parameter((2, PEER_N), name="ref")
    cost = PEER_QY**2 * cvxpy.sum_squares(x[:2, 1:] - ref) + PEER_QU**2 * cvxpy.sum_squares(u)  # (17)
    cons = [x[:, 0] == x0, x[:, 1:] == a @ x[:, :-1] + b @ u, cvxpy.abs(u) <= PEER_LIMIT]  # (10), the box
    with tempfile.TemporaryDirectory(prefix="cvxpygen-") as tmp:
        gen = Path(tmp) / "gen"
        with contextlib.redirect_stdout(io.StringIO()):
            cpg.generate_code(cvxpy.Problem(cvxpy.Minimize(cost), cons), code_dir=str(gen), solver="OSQP",
                              wrapper=False)
        (gen / "c" / "src" / "cpg_example.c").write_text(CPG_MAIN % {"N": PEER_N}, encoding="utf-8")
        build = gen / "c" / "build"
        build.mkdir(exist_ok=True)
        steps = [["cmake", "-DCMAKE_BUILD_TYPE=Release", ".."], ["cmake", "--build", ".", "--target", "cpg_example"]]
        for cmd in steps:
            done = subprocess.run(cmd, cwd=build, capture_output=True, text=True)
            if done.returncode != 0:
                errors = [line for line in done.stdout.splitlines() if "rror" in line] or ["(no message)"]
                return {"skipped": f"the generated code does not build: {errors[0]}"}
        (Path(tmp) / "rows.txt").write_text(_peer_rows(inputs, 0.002), encoding="utf-8")
        out = subprocess.run([str(build / "cpg_example"), str(Path(tmp) / "rows.txt"), str(repeats)],
                             capture_output=True, text=True)
    us, iters = (float(v) for v in out.stdout.split())
    return {"solver": f"cvxpygen {metadata.version('cvxpygen')} (C, OSQP {metadata.version('osqp')} embedded)",
            "sizes": "4 states, 3 inputs, N = 20, box on the inputs", "solve_us": us, "iterations": iters}


def peer(inputs: Path, repeats: int) -> dict:
    """TinyMPC's generated solver on the bounded GPC's sizes: µs per solve and iterations (or why not)."""
    cxx = shutil.which("c++") or shutil.which("g++")
    if tinympc is None or cxx is None:
        return {"skipped": "tinympc not installed (pip install tinympc)" if tinympc is None else "no C++ compiler"}
    a, b, q, r = _peer_problem()
    with tempfile.TemporaryDirectory(prefix="tinympc-") as tmp:
        gen = Path(tmp) / "gen"
        prob = tinympc.TinyMPC()
        codegen_src = Path(tinympc.__file__).parent / "codegen" / "codegen_src"
        with contextlib.redirect_stdout(io.StringIO()):
            prob.setup(a, b, q, r, PEER_N + 1, rho=1.0, u_min=-np.full(3, PEER_LIMIT), u_max=np.full(3, PEER_LIMIT))
            # TinyMPC.codegen's generation step (its data and main), without the Python module it then builds
            prob._solver.codegen(str(gen) + os.sep, False)
        shutil.copytree(codegen_src, gen, dirs_exist_ok=True)
        admm = gen / "tinympc" / "admm.cpp"  # its solve prints a line per call: not part of a solve's time
        admm.write_text(re.sub(r'std::cout << "Solver converged in ".*?std::endl;', "", admm.read_text()), encoding="utf-8")
        eigen = codegen_src / "include" / "Eigen"
        (gen / "bench_main.cpp").write_text(PEER_MAIN % {"N": PEER_N}, encoding="utf-8")
        sources = [gen / "bench_main.cpp", gen / "src" / "tiny_data.cpp",
                   *sorted(p for p in (gen / "tinympc").glob("*.cpp") if p.name != "codegen.cpp")]
        exe = Path(tmp) / "peer"
        build = subprocess.run([cxx, "-O2", "-std=c++17", f"-I{gen / 'include'}", f"-I{gen}", f"-I{eigen}",
                                *map(str, sources), "-o", str(exe)], capture_output=True, text=True)
        if build.returncode != 0:
            errors = [line for line in build.stderr.splitlines() if "error" in line] or build.stderr.splitlines()
            return {"skipped": f"the generated code does not build: {errors[:1]}"}
        (Path(tmp) / "rows.txt").write_text(_peer_rows(inputs, 0.002), encoding="utf-8")
        out = subprocess.run([str(exe), str(Path(tmp) / "rows.txt"), str(repeats)], capture_output=True, text=True)
    us, iters = (float(v) for v in out.stdout.split())
    return {"solver": f"tinympc {metadata.version('tinympc')} codegen (C++, Eigen)",
            "sizes": "4 states, 3 inputs, N = 20, box on the inputs", "solve_us": us, "iterations": iters}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000, help="steps of lockstep data per controller")
    parser.add_argument("--repeats", type=int, default=20, help="passes of the C harness (the fastest is kept)")
    parser.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    args = parser.parse_args(argv)
    rows, saturation_inputs = [], None
    with tempfile.TemporaryDirectory(prefix="bench-export-") as tmp:
        for scenario, label in CASES:
            scn = config.load(scenario)
            done = export_c.export(scn, label, Path(tmp) / f"{scn.name}-{label}", steps=args.steps)
            chk = export_c.check(done.folder, repeats=args.repeats)
            rows.append({"scenario": scn.name, "controller": label, "steps": chk.steps, "deviation": chk.deviation,
                         "c_step_us": chk.step_us, "python_step_us": done.python_step_us})
            if label == "gpc-bounded":
                saturation_inputs = Path(tmp) / "peer_inputs.csv"
                shutil.copy(done.folder / "inputs.csv", saturation_inputs)
        peers = {"cvxpygen": peer_cvxpygen(saturation_inputs, args.repeats),
                 "tinympc": peer(saturation_inputs, args.repeats)}
    print(f"{'scenario':18} {'controller':16} {'steps':>6} {'C vs Python':>12} {'C step [us]':>12} "
          f"{'Python step [us]':>17} {'ratio':>6}")
    for r in rows:
        print(f"{r['scenario']:18} {r['controller']:16} {r['steps']:6d} {r['deviation']:12.3g} {r['c_step_us']:12.2f} "
              f"{r['python_step_us']:17.2f} {r['python_step_us'] / r['c_step_us']:6.1f}")
    for name, result in peers.items():
        if "skipped" in result:
            print(f"peer {name}: skipped ({result['skipped']})")
        else:
            print(f"peer {result['solver']}, {result['sizes']}: {result['solve_us']:.2f} us per solve, "
                  f"{result['iterations']:.1f} iterations per solve (the saturation run's windows)")
    if args.json:
        Path(args.json).write_text(json.dumps({"controllers": rows, "peers": peers}, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
