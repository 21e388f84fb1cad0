"""The package's import direction (``tactiskill.layers.LAYERS``), no import cycles, and module sizes."""

import ast
from pathlib import Path

import pytest

from tactiskill.layers import LAYERS

PKG = Path(__file__).resolve().parents[1] / "tactiskill"
MAX_LINES = 350


def _module(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every tactiskill module ``path`` imports, anywhere in the file (function-level imports included)."""
    mod = _module(path)
    pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "tactiskill"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif (node.module or "").split(".")[0] == "tactiskill":
                target = node.module
            else:
                continue
            for a in node.names:  # `from pkg import submodule` imports the submodule
                sub = f"{target}.{a.name}"
                out.add(sub if (PKG.parent / Path(*sub.split("."))).with_suffix(".py").is_file()
                        or (PKG.parent / Path(*sub.split("."))).is_dir() else target)
    return out


MODULES = {_module(p): p for p in sorted(PKG.rglob("*.py"))}
GRAPH = {m: {i for i in _imports(p) if i != m} for m, p in MODULES.items()}


def _layer(module: str) -> int:
    parts = module.split(".")
    top = "__init__" if len(parts) == 1 else "__main__" if parts[-1] == "__main__" else parts[1]
    for k, names in enumerate(LAYERS):
        if top in names:
            return k
    raise AssertionError(f"{module}: its top-level name {top!r} is in no layer of tactiskill.layers.LAYERS")


def test_every_module_has_a_layer():
    for m in MODULES:
        _layer(m)
    names = [n for layer in LAYERS for n in layer]
    assert len(names) == len(set(names)), "a name appears in two layers"


def test_no_module_imports_a_higher_layer():
    bad = [f"{m} (layer {_layer(m)}) imports {i} (layer {_layer(i)})"
           for m, deps in GRAPH.items() for i in deps if i in MODULES and _layer(i) > _layer(m)]
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(GRAPH.get(m, ())):
            if d not in MODULES:
                continue
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in MODULES:
        if m not in state:
            visit(m)
    # a package's __init__ importing its own submodules is how it re-exports them, not a cycle
    cycles = [c for c in cycles if not any(a.startswith(b + ".") or b.startswith(a + ".") for a, b in zip(c, c[1:]))]
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_size(module):
    n = len(MODULES[module].read_text().splitlines())
    assert n <= MAX_LINES, f"{MODULES[module]} has {n} lines (at most {MAX_LINES})"


def test_the_checker_resolves_relative_imports_and_sees_a_violation():
    """A relative import in a low layer that names a higher one (here: sim/scene.py's own imports, and a
    made-up ``from ..envs import tracking_env`` in sim/) resolves to the right module and breaks the rule."""
    deps = _imports(PKG / "sim" / "scene.py")
    assert "tactiskill.sim.inspire" in deps and "tactiskill.sim.objects" in deps
    fake = PKG / "sim" / "_layer_probe.py"
    fake.write_text("from ..envs import tracking_env\nfrom .. import keys as K\n")
    try:
        probe = _imports(fake)
    finally:
        fake.unlink()
    assert probe == {"tactiskill.envs.tracking_env", "tactiskill.keys"}
    assert _layer("tactiskill.envs.tracking_env") > _layer("tactiskill.sim._layer_probe") > _layer("tactiskill.keys")
