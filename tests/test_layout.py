"""The package's architecture: stages import only downwards, no private names cross modules,
no import cycles, a short top level, and `import vmjax` leaves equinox unloaded (so that the
command line can configure it first)."""

import ast
import pathlib
import subprocess
import sys

import pytest

import vmjax

ROOT = pathlib.Path(vmjax.__file__).parent

# Shared helpers at the top, then the stages in the order they may import each other. The
# theory stands alone: it may use the shared helpers only.
RANK = {
    "_domains": 0,
    "_custom_types": 0,
    "_util": 0,
    "_results": 0,
    "_plotting": 0,
    "mesh": 1,
    "theory": 1,
    "topology": 2,
    "physics": 3,
    "dynamics": 4,
    "sweeps": 5,
    "inference": 5,
    "analysis": 6,
    "reproduce": 7,
    "cli": 8,
}
SHARED = {k for k, r in RANK.items() if r == 0}


def _modules():
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path


def _imports(module: str, path: pathlib.Path, top_level_only=False):
    """(target module, imported names) of every `from ... import` of a vmjax module."""
    tree = ast.parse(path.read_text())
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    nodes = tree.body if top_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "vmjax" or target.startswith("vmjax."):
                yield target, [a.name for a in node.names]


def _stage(module: str, name: str | None = None) -> str:
    parts = module.split(".")
    if len(parts) == 1:  # `from vmjax import x` / `from .. import theory`
        return name or "vmjax"
    return parts[1]


def test_stages_import_only_downwards():
    bad = []
    for module, path in _modules():
        if module == "vmjax":
            continue
        here = _stage(module)
        for target, names in _imports(module, path):
            for name in names:
                there = _stage(target, name)
                if there == "vmjax":  # the public API: only the command line may use it
                    if here != "cli":
                        bad.append((module, target, name))
                    continue
                if there == here or there not in RANK:
                    continue
                if RANK[there] > RANK[here] or (here == "theory" and there not in SHARED):
                    bad.append((module, target, name))
    assert not bad, f"imports against the stage order: {bad}"


def test_stages_do_not_import_the_public_api():
    """`import vmjax` or `import vmjax.x` inside a stage (at any depth, in functions too) reaches
    the public API, which only the command line may use: a stage imports what it needs from the
    stages below it, by relative imports."""
    bad = []
    for module, path in _modules():
        if module == "vmjax" or _stage(module) == "cli":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name == "vmjax" or alias.name.startswith("vmjax."):
                        bad.append((module, alias.name, node.lineno))
            elif isinstance(node, ast.ImportFrom) and not node.level:
                if node.module and (node.module == "vmjax" or node.module.startswith("vmjax.")):
                    bad.append((module, node.module, node.lineno))
    assert not bad, f"stages importing vmjax's public API: {bad}"


def test_no_private_names_cross_modules():
    bad = [
        (module, target, name)
        for module, path in _modules()
        for target, names in _imports(module, path)
        for name in names
        if name.startswith("_") and not name.startswith("__") and not name == "_validate"
    ]
    # `theory._validate` is a private module imported as a whole (`from . import _validate`).
    assert not bad, f"private names imported from other modules: {bad}"


def test_no_import_cycles():
    modules = dict(_modules())
    graph = {}
    for module, path in modules.items():
        edges = set()
        for target, names in _imports(module, path, top_level_only=True):
            for name in names:
                sub = f"{target}.{name}"
                edges.add(sub if sub in modules else target)
        graph[module] = {t for t in edges if t in modules and not module.startswith(t + ".")}
    state: dict[str, int] = {}

    def visit(u, stack):
        state[u] = 1
        stack.append(u)
        for v in graph[u]:
            if state.get(v) == 1:
                pytest.fail(f"import cycle: {' -> '.join(stack[stack.index(v) :] + [v])}")
            if v not in state:
                visit(v, stack)
        stack.pop()
        state[u] = 2

    for module in graph:
        if module not in state:
            visit(module, [])


def test_short_top_level():
    files = sorted(p.name for p in ROOT.glob("*.py"))
    assert len(files) <= 6, files
    packages = sorted(p.name for p in ROOT.iterdir() if (p / "__init__.py").exists())
    assert set(packages) == {k for k, r in RANK.items() if r > 0}, packages


def test_public_names_resolve_and_import_is_light():
    for name in vmjax.__all__:
        assert getattr(vmjax, name) is not None, name
    code = (
        "import sys, vmjax, vmjax.cli; "
        "assert 'equinox' not in sys.modules and 'diffrax' not in sys.modules; "
        "vmjax.simulate; assert 'equinox' in sys.modules"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]


def _init_names(path: pathlib.Path) -> set[str]:
    return {
        a.asname or a.name
        for node in ast.parse(path.read_text()).body
        if isinstance(node, ast.ImportFrom)
        for a in node.names
    }


def test_one_export_list_per_package():
    """A stage's public names are those its `__init__` imports; its internals (what other stages
    need but users should not) are in `<stage>/internal.py`, never both; private modules keep
    no `__all__` of their own to drift from the package's."""
    for init in sorted(ROOT.glob("*/__init__.py")):
        internal = init.parent / "internal.py"
        if internal.exists():
            both = _init_names(init) & _init_names(internal)
            assert not both, f"{init.parent.name}: public and internal: {sorted(both)}"
    stray = [
        str(p.relative_to(ROOT))
        for p in sorted(ROOT.glob("*/**/*.py"))
        if p.name not in ("__init__.py", "internal.py")
        and any(
            isinstance(n, ast.Assign)
            and any(getattr(t, "id", None) == "__all__" for t in n.targets)
            for n in ast.parse(p.read_text()).body
        )
    ]
    assert not stray, f"private modules with an `__all__`: {stray}"


def test_stages_import_other_stages_through_their_package_or_internal():
    """`from ..dynamics._segment import x` in another stage bypasses the package's export list:
    cross-stage imports go through `vmjax.<stage>` (public) or `vmjax.<stage>.internal`."""
    bad = []
    for module, path in _modules():
        here = _stage(module) if module != "vmjax" else "vmjax"
        for target, _ in _imports(module, path):
            parts = target.split(".")
            if len(parts) >= 3 and parts[1] != here and parts[1] in RANK:
                if parts[2] != "internal" and parts[2].startswith("_"):
                    bad.append((module, target))
    assert not bad, f"imports of another stage's private modules: {bad}"


def test_moved_internals_still_resolve_with_a_warning():
    import vmjax.dynamics
    import vmjax.dynamics.internal

    with pytest.warns(DeprecationWarning, match="vmjax.dynamics.internal.segment_impl"):
        f = vmjax.dynamics.segment_impl
    assert f is vmjax.dynamics.internal.segment_impl
    with pytest.raises(AttributeError):
        vmjax.dynamics.no_such_name  # noqa: B018


def _code_lines(fn: ast.FunctionDef, lines: list[str]) -> int:
    """Lines of code of a function: not its docstring, blank lines or comments."""
    body = fn.body
    doc = isinstance(body[0], ast.Expr) and isinstance(
        getattr(body[0], "value", None), ast.Constant
    )
    start = body[1].lineno if doc and len(body) > 1 else body[0].lineno
    if doc and len(body) == 1:
        return 0
    code = (s.strip() for s in lines[start - 1 : fn.end_lineno])
    return sum(1 for s in code if s and not s.startswith("#"))


def test_no_function_over_120_lines_of_code():
    long = []
    for module, path in _modules():
        text = path.read_text()
        lines = text.splitlines()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = _code_lines(node, lines)
                if n > 120:
                    long.append((module, node.name, n))
    assert not long, f"functions over 120 lines of code: {long}"
