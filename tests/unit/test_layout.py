"""The package map of the README's Development section, held to the code: each package
imports only the packages below it, no module imports itself round a circle, and imports sit
at the top of their module (but for optional extras). That no module outside ``gbtest/plant/``
names a formulation's class is tests/unit/plant/test_contract.py's."""

from __future__ import annotations

import ast
import os
import subprocess
import sys

from support import ROOT

PACKAGE = ROOT / "gbtest"
# From the top of the map down: a package may import any package after it, none before.
LAYERS = ("cli", "bench", "session", "identify", "report", "run", "scoring", "scenario", "egs",
          "can", "faults", "plant", "hydraulics", "mechanics", "base")  # fmt: skip
OPTIONAL_EXTRAS = ("rerun", "dask", "distributed")  # imported where used, so gbtest runs without


def _modules() -> dict[str, ast.Module]:
    out = {}
    for f in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(f.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        out[name] = ast.parse(f.read_text(), str(f))
    return out


MODULES = _modules()


def _layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "base"
    # the command line, python -m gbtest's way to it, and pytest's face
    if parts[1] in ("cli", "__main__", "pytest_plugin"):
        return "cli"
    return parts[1] if (PACKAGE / parts[1]).is_dir() else "base"


def _imports(tree: ast.Module) -> list[tuple[ast.stmt, str]]:
    """Every import of the module (at any depth) with the gbtest module it names, or the
    top-level package of another distribution."""
    out: list[tuple[ast.stmt, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module == "gbtest":
                out += [(node, f"gbtest.{a.name}") for a in node.names]
            elif node.module.startswith("gbtest."):
                for a in node.names:
                    sub = f"{node.module}.{a.name}"
                    out.append((node, sub if sub in MODULES else node.module))
            else:
                out.append((node, node.module))
        elif isinstance(node, ast.Import):
            out += [(node, a.name) for a in node.names]
    return out


def test_each_package_imports_only_the_packages_below_it() -> None:
    wrong = []
    for module, tree in MODULES.items():
        here = LAYERS.index(_layer(module))
        for node, target in _imports(tree):
            if target.split(".")[0] != "gbtest":
                continue
            there = LAYERS.index(_layer(target))
            if there < here:
                wrong.append(f"{module}:{node.lineno} imports {target}")
    assert not wrong, "\n".join(wrong)


def test_no_import_circles() -> None:
    graph = {m: {t for _, t in _imports(tree) if t in MODULES and t != m}
             for m, tree in MODULES.items()}  # fmt: skip
    done: set[str] = set()

    def visit(m: str, path: list[str]) -> None:
        if m in path:
            raise AssertionError("import circle: " + " -> ".join([*path[path.index(m) :], m]))
        if m in done:
            return
        for t in sorted(graph[m]):
            visit(t, [*path, m])
        done.add(m)

    for m in MODULES:
        visit(m, [])


def test_imports_sit_at_the_top_but_for_optional_extras() -> None:
    inside = []
    for module, tree in MODULES.items():
        # at module level, a platform's choice (``if sys.platform == ...``) included
        top = {id(n) for n in tree.body}
        for n in tree.body:
            if isinstance(n, ast.If):
                top |= {id(m) for m in (*n.body, *n.orelse)}
        for node, target in _imports(tree):
            if id(node) not in top and target.split(".")[0] not in OPTIONAL_EXTRAS:
                inside.append(f"{module}:{node.lineno} imports {target} inside a function")
    assert not inside, "\n".join(inside)


def test_scipy_is_imported_as_the_package() -> None:
    """scipy loads a subpackage on first use of ``scipy.<sub>``; ``from scipy.integrate
    import ...`` at the top of a module would load it (and scipy.special, scipy.stats) for
    every command, ``gbtest --help`` too."""
    named = [
        f"{module}:{node.lineno} imports {target}"
        for module, tree in MODULES.items()
        for node, target in _imports(tree)
        if target.startswith("scipy.")
    ]
    assert not named, "\n".join(named)


def test_the_cli_starts_without_the_solvers() -> None:
    """What ``gbtest --help`` and ``check`` pay for: the solvers and filters load on use."""
    probe = (
        "import sys, gbtest.cli; "
        "print(' '.join(m for m in ('scipy.integrate', 'scipy.signal', 'scipy.optimize', "
        "'scipy.ndimage', 'scipy.linalg') if m in sys.modules))"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"imported at start-up: {out.stdout.strip()}"


def test_the_readme_map_lists_every_package() -> None:
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("### The map") :]
    for layer in LAYERS[:-1]:
        name = "cli.py" if layer == "cli" else f"{layer}/"
        assert f"`{name}`" in section, name
