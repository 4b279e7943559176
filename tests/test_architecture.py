"""The house rules, checked on the source: the import graph, module and function sizes, words.

- The project installs one import name, ``sliding_star``: the repository's top-level folders
  ``controllers/``, ``planners/``, ``scenarios/`` and ``mjcf/`` are ``sliding_star.controllers``
  and so on, and nothing imports them by a top-level name.
- The project's modules import each other without a cycle, counting imports inside functions,
  and only downward through the layers (``LAYERS``): errors -> builders -> model -> plant ->
  robots -> controllers -> planners -> scenarios -> benchmarks (examples and tests may import
  anything).
- Every import is at the top of its module (module level, possibly inside ``try`` or
  ``if TYPE_CHECKING``), never inside a function or a class.
- No module of the product is over 700 lines; no function (Python or C) is over 80 lines unless
  its docstring (or the comment above a C function) has a line ``Long: <reason>``.
- The product is self-contained: it names no tracker item and links to no file outside the
  repository.
- Controllers, planners, scenarios and benchmarks use a robot model through its protocol
  (``sliding_star.model.protocol.Model``): no ``isinstance`` on a model's concrete class
  (``RobotModel``, ``GenericModel``), no union of the two, no ``*_generic`` twin of a function.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Folders of the repository installed under another name (pyproject.toml's package-dir).
MAPPED = {"controllers": "sliding_star.controllers", "planners": "sliding_star.planners",
          "scenarios": "sliding_star.scenarios", "mjcf": "sliding_star.mjcf"}
#: The layers, bottom first: a module imports only from its own layer and those before it.
LAYERS = ["sliding_star.errors", "sliding_star.mjcf", "sliding_star.builders", "sliding_star.model", "sliding_star",
          "sliding_star.plant", "sliding_star.robots", "sliding_star.controllers", "sliding_star.planners",
          "sliding_star.scenarios", "benchmarks"]
PRODUCT = ["sliding_star", "controllers", "planners", "scenarios", "mjcf", "benchmarks"]  # folders
FREE = ["examples", "tests"]  # may import any layer
#: Folders holding the project's C sources.
C_FOLDERS = [ROOT / "sliding_star", ROOT / "controllers" / "c", ROOT / "controllers" / "export" / "c"]
MAX_MODULE_LINES = 700
MAX_FUNCTION_LINES = 80
LONG_REASON = re.compile(r"^\s*(\*\s*|//\s*)?Long: \S", re.MULTILINE)


def _python_files(packages: list[str]) -> list[Path]:
    return sorted(p for pkg in packages for p in (ROOT / pkg).rglob("*.py") if ".venv" not in p.parts)


def _c_files() -> list[Path]:
    return sorted(p for folder in C_FOLDERS for p in folder.rglob("*.[ch]"))


def _module_name(path: Path) -> str:
    """The installed name of a source file (``controllers/gpc.py`` is ``sliding_star.controllers.gpc``)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    if parts[0] in MAPPED:
        parts = MAPPED[parts[0]].split(".") + parts[1:]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in _python_files(PRODUCT + FREE)}
#: Compiled extension modules (leaves of the graph), as setup.py names them.
EXTENSIONS = set(re.findall(r'extension\("([\w.]+)"', (ROOT / "setup.py").read_text(encoding="utf-8")))


def _resolve(importer: str, node: ast.ImportFrom | ast.Import) -> list[str]:
    """Project modules an import statement loads (a submodule where a name is one)."""
    targets: list[str] = []
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            pkg = importer.split(".")
            is_pkg = MODULES[importer].name == "__init__.py"
            pkg = pkg if is_pkg else pkg[:-1]
            pkg = pkg[: len(pkg) - (node.level - 1)]
            base = ".".join(pkg + ([base] if base else []))
        names = [
            f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES.keys() | EXTENSIONS else base for a in node.names
        ]
    for name in names:
        if name in EXTENSIONS:
            continue
        while name and name not in MODULES:
            name = name.rpartition(".")[0]
        if name and name != importer:
            targets.append(name)
    return targets


def _imports(path: Path) -> tuple[list[tuple[ast.stmt, bool]], ast.Module]:
    """Every import statement of a module, with whether it is at module level."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[tuple[ast.stmt, bool]] = []

    def visit(node: ast.AST, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append((child, top))
            nested = isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda))
            visit(child, top and not nested)

    visit(tree, True)
    return found, tree


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        edges: set[str] = set()
        for node, _top in _imports(path)[0]:
            edges.update(_resolve(name, node))
        graph[name] = edges
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            strong(v)
    return out


def _layer(module: str) -> int | None:
    """Index in LAYERS of the longest layer name that is the module or a package above it."""
    best = None
    for i, layer in enumerate(LAYERS):
        if (module == layer or module.startswith(layer + ".")) and (best is None or len(layer) > len(LAYERS[best])):
            best = i
    return best


def test_the_graph_is_found():
    graph = _graph()
    assert {"sliding_star.controllers", "sliding_star.scenarios.cli", "sliding_star.model.closed_form"} <= set(graph)
    assert "sliding_star.model.protocol" in graph["sliding_star.controllers.gpc_controller"]
    assert "sliding_star.controllers.api" in graph["sliding_star.scenarios.closed_loop"]
    assert "sliding_star.scenarios.closed_loop" in graph["sliding_star.scenarios.runner"]
    assert EXTENSIONS >= {"sliding_star.model._kernels", "sliding_star.controllers._kernels"}
    assert _layer("sliding_star.model.mjcf_model") < _layer("sliding_star.plant.plant") < _layer("sliding_star.robots")
    assert _layer("sliding_star") == LAYERS.index("sliding_star")


TOP_LEVEL_IMPORT = re.compile(r"^\s*(?:from|import)\s+(controllers|planners|scenarios|mjcf)\b", re.MULTILINE)


def test_one_import_name():
    """Nothing imports the project's folders by a top-level name (they install as sliding_star.*),
    in code or in the docs' examples."""
    texts = _python_files(PRODUCT + FREE) + sorted((ROOT / "docs").rglob("*.md")) + [ROOT / "README.md"]
    hits = [f"{p.relative_to(ROOT)}: {m.group(0).strip()}" for p in texts if p != Path(__file__).resolve()
            for m in TOP_LEVEL_IMPORT.finditer(p.read_text(encoding="utf-8"))]
    assert hits == []


def test_no_import_cycle():
    assert _cycles(_graph()) == []


def test_no_upward_import():
    upward = [
        f"{src} imports {dst}"
        for src, dsts in _graph().items()
        for dst in dsts
        if _layer(src) is not None and _layer(dst) is not None and _layer(dst) > _layer(src)
    ]
    assert upward == []


def test_every_import_at_module_top():
    inner = []
    for name, path in MODULES.items():
        for node, top in _imports(path)[0]:
            if not top:
                inner.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert inner == []


def test_modules_are_small():
    big = {
        str(p.relative_to(ROOT)): n
        for p in _python_files(PRODUCT + ["examples"]) + [c for c in _c_files() if c.suffix == ".c"]
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES
    }
    assert big == {}


def test_python_functions_are_short_or_say_why():
    long = []
    for path in _python_files(PRODUCT + ["examples"]):
        tree = _imports(path)[1]
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                doc = ast.get_docstring(node) or ""
                if length > MAX_FUNCTION_LINES and not LONG_REASON.search(doc):
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({length} lines)")
    assert long == []


def _c_functions(text: str) -> list[tuple[str, int, int]]:
    """(name, first line, length) of each top-level C function definition."""
    lines = text.splitlines()
    out = []
    i = 0
    while i < len(lines):
        line = lines[i]
        m = re.match(r"^(?:static\s+)?[\w\s\*]+?\b(\w+)\s*\([^;]*$", line)
        if m and not line.startswith((" ", "\t", "#", "/", "}")):
            j = i
            while j < len(lines) and not lines[j].rstrip().endswith("{") and ";" not in lines[j]:
                j += 1
            if j < len(lines) and lines[j].rstrip().endswith("{"):
                k = j + 1
                while k < len(lines) and not lines[k].startswith("}"):
                    k += 1
                out.append((m.group(1), i, k - i + 1))
                i = k
        i += 1
    return out


def test_c_functions_are_short_or_say_why():
    long = []
    for path in _c_files():
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for name, first, length in _c_functions(text):
            above = "\n".join(lines[max(0, first - 12):first])
            if length > MAX_FUNCTION_LINES and not LONG_REASON.search(above):
                long.append(f"{path.relative_to(ROOT)}:{first + 1} {name} ({length} lines)")
    assert long == []


def test_c_function_finder_finds_functions():
    text = "static int f(int a,\n             int b) {\n    return a;\n}\nint g(void) {\n}\n"
    assert [(n, L) for n, _, L in _c_functions(text)] == [("f", 4), ("g", 2)]


def _product_texts() -> list[Path]:
    exts = ("*.py", "*.md", "*.toml", "*.c", "*.h", "*.xml", "*.cfg", "*.txt")
    files = [ROOT / "README.md", ROOT / "pyproject.toml", ROOT / "setup.py", ROOT / ".ci" / "run"]
    for pkg in PRODUCT + FREE + ["docs"]:
        for ext in exts:
            files += [p for p in (ROOT / pkg).rglob(ext) if ".venv" not in p.parts]
    return sorted(set(p for p in files if p.exists() and p != Path(__file__).resolve()))


# Built from pieces so that this file does not match itself.
TRACKER_WORDS = re.compile(r"(?i:\b" + "iss" + r"ues?\s+#?\d+)|\b" + "SP" + r"EC\b|\.\./" + "sha" + "red")


@pytest.mark.parametrize("flag", ["use_" + "fast_path", "use_" + "compiled"])
def test_no_route_flags(flag):
    hits = [str(p.relative_to(ROOT)) for p in _product_texts() if flag in p.read_text(encoding="utf-8")]
    assert hits == []


def test_no_tracker_words():
    hits = []
    for path in _product_texts():
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if TRACKER_WORDS.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:80]}")
    assert hits == []


#: Folders that see a robot model only through its protocol.
MODEL_USERS = ["sliding_star/plant", "sliding_star/robots", "controllers", "planners", "scenarios", "benchmarks"]
MODEL_CLASSES = r"(?:RobotModel|GenericModel)"
#: A switch on a model's concrete class, a union of the two, a twin of a function for one of them.
MODEL_SWITCHES = {
    "isinstance on a model class": re.compile(r"isinstance\([^)]*\b" + MODEL_CLASSES + r"\b"),
    "union of the model classes": re.compile(r"\b" + MODEL_CLASSES + r"\s*\|\s*" + MODEL_CLASSES + r"\b|Union\[\s*"
                                             + MODEL_CLASSES + r"\s*,"),
    "generic twin": re.compile(r"^\s*def\s+(?:_\w*_generic|\w*_generic\b)", re.MULTILINE),
}


def test_models_are_used_through_their_protocol():
    hits = []
    for path in _python_files(MODEL_USERS):
        text = path.read_text(encoding="utf-8")
        for what, pattern in MODEL_SWITCHES.items():
            for m in pattern.finditer(text):
                line = text.count("\n", 0, m.start()) + 1
                hits.append(f"{path.relative_to(ROOT)}:{line}: {what}: {m.group(0).strip()}")
    assert hits == []


@pytest.mark.parametrize("line, what", [
    ("    if isinstance(model, RobotModel):", "isinstance on a model class"),
    ("if not isinstance(m, (GenericModel, Plant)):", "isinstance on a model class"),
    ("NominalModel = RobotModel | GenericModel", "union of the model classes"),
    ("Either = Union[RobotModel, GenericModel]", "union of the model classes"),
    ("def _rk4_generic(model, y):", "generic twin"),
    ("    def simulate_generic(self):", "generic twin"),
])
def test_model_switch_finder_finds_switches(line, what):
    assert MODEL_SWITCHES[what].search(line)
    assert not any(p.search("def _fast_step_runs(self, model: Model) -> bool:") for p in MODEL_SWITCHES.values())
