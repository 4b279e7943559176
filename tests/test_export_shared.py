"""The exported C shares the compiled kernels' plain C instead of holding copies of it.

``sliding-star export-c`` writes the kernels' own plain-C headers (``generator.KERNEL_HEADERS``: the
model in closed form, the velocity part of the GPC's linearization, its prediction and stacked
system, the Householder QR, the Riccati recursion, the QP) into the folder it exports, read from the installed package: line for line the
same, but for their includes of one another (``_qp.h`` is ``ssc_qp.h`` there); the templates of the
export repeat no run of a kernel's lines, so that a fix in a kernel reaches the export. The workspace sizes the generator bakes into ``ssc_params.h`` are those the shared headers'
layouts need: a C program on the headers prints them (``ric_workspace_size``, ``qp_work_doubles``).
tests/test_export_c.py checks the exported step against the Python controllers.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from sliding_star.controllers import export
from sliding_star.controllers.export import generator
from sliding_star.scenarios import export_c

ROOT = Path(__file__).resolve().parents[1]
#: Where each package of ``KERNEL_HEADERS`` lives in the checkout.
PACKAGE_DIRS = {"sliding_star.model": ROOT / "sliding_star" / "model", "sliding_star.controllers": ROOT / "controllers"}
TEMPLATES = ROOT / "controllers" / "export" / "c"
KERNEL_C = sorted([*(ROOT / "controllers" / "c").glob("*.[ch]"), *(ROOT / "sliding_star" / "model").glob("*.[ch]")])
#: The longest run of identical lines (not counting blank lines and lone braces) a template may share
#: with a kernel's C: a few lines of the same loop happen; a function does not.
MAX_SHARED_RUN = 5
needs_cc = pytest.mark.skipif(export_c.compiler() is None, reason="no C compiler (cc, gcc or clang) on PATH")


def _kernel_path(name: str) -> Path:
    package, path = generator.KERNEL_HEADERS[name]
    return PACKAGE_DIRS[package] / path


@pytest.mark.parametrize("name", sorted(generator.KERNEL_HEADERS))
def test_kernel_headers_are_exported_as_they_are(name):
    source = _kernel_path(name).read_text(encoding="utf-8")
    exported = export.template(name)
    assert not (TEMPLATES / name).exists()  # no second copy among the templates
    pairs = list(zip(source.splitlines(), exported.splitlines(), strict=True))
    renamed = [(a, b) for a, b in pairs if a != b]  # the includes of the other kernel headers alone
    assert all(b.startswith('#include "ssc_') and a == b.replace('"ssc_', '"_') for a, b in renamed), renamed
    assert set(re.findall(r"#include <([^>]+)>", source)) <= {"math.h", "stddef.h", "string.h", "float.h"}
    assert not re.search(r"Py[A-Z_]\w*|npy_|PyObject", source), name  # no Python or NumPy API
    assert set(re.findall(r'#include "([^"]+)"', exported)) <= set(generator.KERNEL_HEADERS), name


def test_every_listed_file_is_a_template_or_a_kernel_header():
    listed = {f for files in generator.TEMPLATES.values() for f in files}
    assert listed == {f for f in listed if (TEMPLATES / f).is_file() or f in generator.KERNEL_HEADERS}
    templates = {p.name for p in TEMPLATES.glob("*.[ch]")}
    assert templates <= listed  # no template left over


def _lines(path: Path) -> list[str]:
    return [" ".join(line.split()) for line in path.read_text(encoding="utf-8").splitlines()]


def _counted(line: str) -> bool:
    return len(line) > 3 and line not in ("} else {", "/*", "*/")


def _longest_shared_run(a: list[str], b: list[str]) -> tuple[int, int]:
    """(length in counted lines, line of a where it starts) of the longest run of equal lines."""
    at = {}
    for j, line in enumerate(b):
        at.setdefault(line, []).append(j)
    best = (0, 0)
    for i, line in enumerate(a):
        if not _counted(line):
            continue
        for j in at.get(line, []):
            n = 0
            while i + n < len(a) and j + n < len(b) and a[i + n] == b[j + n]:
                n += 1
            best = max(best, (sum(_counted(x) for x in a[i:i + n]), -(i + 1)))
    return best[0], -best[1]


def test_templates_repeat_no_kernel_code():
    kernels = {path: _lines(path) for path in KERNEL_C}
    shared = []
    for template in sorted(TEMPLATES.glob("*.[ch]")):
        lines = _lines(template)
        for path, kernel in kernels.items():
            run, line = _longest_shared_run(lines, kernel)
            if run > MAX_SHARED_RUN:
                shared.append(f"{template.name}:{line} ~ {path.relative_to(ROOT)} ({run} lines)")
    assert shared == []


#: (N, N_u, designed inputs, outputs k, incremental, tail) of GPCs: Sliding Star (k = 2), star4 and
#: rotary_platform (k = 3), held and zero tails, N_u = N and N_u < N.
CASES = [(20, 20, 3, 2, False, "hold"), (20, 5, 3, 2, True, "hold"), (20, 5, 2, 2, True, "zero"),
         (10, 3, 4, 3, False, "hold"), (15, 15, 4, 3, True, "zero"), (12, 4, 3, 3, True, "hold")]

PROGRAM = """#include <stdio.h>
#include "_riccati.h"
#include "_qp.h"
int main(void) {
    static const int cases[][6] = {%s};
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        const int *c = cases[i], nx = c[4] ? 3 * c[3] : 2 * c[3], cols = c[1] * c[2];
        const ric_dims d = {nx, c[2], c[3], c[0], 0, c[1], c[5]};
        printf("%%zu %%zu %%zu\\n", ric_workspace_size(&d), qp_work_doubles(cols, 0) + (size_t)cols,
               qp_work_ints(cols, 0));
    }
    return 0;
}
"""


@needs_cc
def test_baked_workspaces_are_the_shared_layouts(tmp_path):
    rows = ", ".join("{%d, %d, %d, %d, %d, %d}" % (n, n_u, nu, k, int(inc), 0 if tail == "hold" else 1)
                     for n, n_u, nu, k, inc, tail in CASES)
    source = tmp_path / "sizes.c"
    source.write_text(PROGRAM % rows, encoding="utf-8")
    exe = tmp_path / "sizes"
    build = subprocess.run([export_c.compiler(), "-std=c99", f"-I{ROOT / 'controllers' / 'c'}", str(source), "-lm",
                            "-o", str(exe)], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    got = [tuple(int(v) for v in line.split()) for line in subprocess.run(
        [str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()]
    want = [(generator.riccati_workspace(n, n_u, nu, k, inc, tail), generator.qp_workspace(n_u * nu), n_u * nu)
            for n, n_u, nu, k, inc, tail in CASES]
    assert got == want  # qp_work_ints: the qp_iwork[SSC_COLS] of ssc.h
