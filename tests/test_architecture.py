"""The architecture as data: imports point one way, modules stay small, the docs name
only modules that exist."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("handsim", "planners")
#: The composition layer: the only modules of handsim/ that may import planners/.
COMPOSITION = (
    "handsim.pipeline",
    "handsim.datasets",
    "handsim.bench",
    "handsim.cli",
    "handsim.motion.postures",  # builds the shipped posture table with planners.closing
)
#: Module size limit (lines) of the issue that split the monoliths.
MAX_LINES = 600
MAX_FUNCTION_LINES = 80


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


MODULES = _modules()


def _imports(path: Path) -> list[tuple[str, bool]]:
    """(imported internal module, at module level?) for every import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top = {id(n) for n in tree.body}
    typing_only: set[int] = set()  # `if TYPE_CHECKING:` imports never run
    for n in tree.body:  # imports inside a module-level `if`/`try` are module level too
        if isinstance(n, ast.If) and ast.unparse(n.test).endswith("TYPE_CHECKING"):
            typing_only |= {id(c) for c in ast.walk(n)}
        elif isinstance(n, ast.If | ast.Try):
            top |= {id(c) for c in ast.walk(n)}
    out = []
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # `from a.b import c`: the submodule a.b.c if there is one, else a.b itself
            subs = [f"{node.module}.{a.name}" for a in node.names]
            names = [s for s in subs if s in MODULES] or [node.module]
        else:
            continue
        for name in names:
            if name in MODULES:
                out.append((name, id(node) in top))
    return out


def _is_composition(module: str) -> bool:
    return any(module == c or module.startswith(c + ".") for c in COMPOSITION)


def _closure(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, stack = set(), [start]
    while stack:
        m = stack.pop()
        for n in graph.get(m, ()):
            if n not in seen:
                seen.add(n)
                stack.append(n)
    return seen


def test_the_library_never_imports_the_planners():
    bad = [
        (m, target)
        for m, path in MODULES.items()
        if m.startswith("handsim") and not _is_composition(m)
        for target, _ in _imports(path)
        if target.split(".")[0] == "planners"
    ]
    assert not bad, f"handsim modules outside the composition layer import planners: {bad}"


def test_no_function_level_import_dodges_a_cycle():
    """A module may import inside a function to defer a heavy dependency, never to
    break a cycle: the module it imports must not import it back at module level."""
    graph = {m: {t for t, top in _imports(p) if top} for m, p in MODULES.items()}
    dodges = []
    for m, path in MODULES.items():
        for target, top in _imports(path):
            if not top and m in _closure(graph, target):
                dodges.append((m, target))
    assert not dodges, f"function-level imports that hide a cycle: {sorted(set(dodges))}"


def test_module_level_imports_are_acyclic_between_layers():
    graph = {m: {t for t, top in _imports(p) if top} for m, p in MODULES.items()}
    cycles = [m for m in graph if m in _closure(graph, m) and not m.endswith("__init__")]
    assert not [c for c in cycles if "." in c], f"import cycles through {cycles}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_modules_stay_small(module):
    lines = MODULES[module].read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_LINES, f"{module}: {lines} lines (split it into topic modules)"


def test_long_functions_say_why():
    """Functions over ~80 lines are split into named steps, or say in their docstring
    why they are not ("Long because ...")."""
    silent = []
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                body = node.body[1:] if ast.get_docstring(node) else node.body
                start = body[0].lineno if body else node.lineno
                length = node.end_lineno - start + 1  # the code, without its docstring
                if length > MAX_FUNCTION_LINES and "Long because" not in (
                    ast.get_docstring(node) or ""
                ):
                    silent.append(f"{module}.{node.name} ({length} lines)")
    assert not silent, f"long functions without a reason: {silent}"


def test_architecture_doc_names_only_modules_that_exist():
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    layout = text.split("## Layout", 1)[1].split("## ", 1)[0]
    missing = []
    folders: dict[int, str] = {}  # indent -> the folder a line at that indent is in
    for line in layout.splitlines():
        m = re.match(r"^(\s*)([\w./-]+)\s", line + " ")
        if not m or not m.group(2).strip():
            continue
        indent, name = len(m.group(1)), m.group(2)
        if not name.endswith((".py", "/")) and indent:
            continue  # a continuation of the previous line's description
        parent = "" if indent == 0 else folders.get(indent)
        if parent is None:
            continue
        path = parent + name
        if not (ROOT / path).exists():
            missing.append(path)
        if name.endswith("/"):
            folders = {k: v for k, v in folders.items() if k <= indent}
            folders[indent + 2] = path
    assert not missing, f"docs/architecture.md names what does not exist: {missing}"


def test_every_object_source_gives_the_one_object_protocol():
    from handsim.objects import ObjectLike, load

    for spec in ("ycb:mug", "primitive:sphere:0.03", "pybullet:duck"):
        assert isinstance(load(spec), ObjectLike), spec
