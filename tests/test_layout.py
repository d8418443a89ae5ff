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
