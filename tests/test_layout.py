"""The stage boundaries of shared/design/ARCHITECTURE.md hold: each stage imports only what it may.

Every import statement of a stage's modules counts, the ones inside functions too.
Shared by all stages: bindelta (the package root), bindelta.geometry, bindelta.errors,
bindelta.shards (the file format between render/ and data/), and bindelta.assets.
"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: stage -> the stages it must never import
FORBIDDEN = {
    "render": ("data", "train", "evaluate"),
    "data": ("render", "train", "evaluate"),
    "train": ("evaluate", "render"),
    "evaluate": (),
}


def imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path`` (relative ones resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = ["bindelta", *path.relative_to(ROOT).parent.parts]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name))
            out += [(node.lineno, f"{name}.{a.name}") for a in node.names]  # `from bindelta import train`
    return out


def stage_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "bindelta" else None


@pytest.mark.parametrize("stage", list(FORBIDDEN))
def test_stage_imports_only_what_it_may(stage):
    bad = []
    for path in sorted((ROOT / stage).rglob("*.py")):
        for line, module in imported_modules(path):
            if stage_of(module) in FORBIDDEN[stage]:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert not bad, "\n".join(bad)


def test_evaluate_uses_the_trainers_outputs_not_its_loop():
    bad = [f"{p.relative_to(ROOT)}:{line} imports {m}" for p in sorted((ROOT / "evaluate").rglob("*.py"))
           for line, m in imported_modules(p) if m.startswith("bindelta.train.trainer")]
    assert not bad, "\n".join(bad)


def test_shared_modules_import_no_stage():
    for name in ("geometry.py", "errors.py", "shards.py", "__init__.py"):
        stages = {stage_of(m) for _, m in imported_modules(ROOT / name)} - {None}
        assert not stages & {"render", "data", "train", "evaluate"}, (name, stages)


def test_the_rule_can_fail(tmp_path):
    """The parser sees lazy and relative imports (so the rule above is not vacuous)."""
    probe = ROOT / "render" / "_probe_for_test.py"
    probe.write_text("def f():\n    from bindelta.data import rendered\n    from ..train import models\n")
    try:
        names = [m for _, m in imported_modules(probe)]
        assert "bindelta.data" in names and "bindelta.train.models" in names
    finally:
        probe.unlink()


# --------------------------------------------------------------------------- #
# the structure a maintainer meets first (issue 27): short functions, logging not callbacks
# --------------------------------------------------------------------------- #
LIBRARY = ("assets", "render", "data", "train", "evaluate")
SHARED = ("geometry.py", "errors.py", "shards.py", "__init__.py")
MAX_FUNCTION_LINES = 60
CALLBACK_NAMES = {"warn", "log", "note", "say", "progress"}


def library_functions():
    """(path, function node) of every function and method in the library's modules."""
    paths = [ROOT / n for n in SHARED] + [p for s in LIBRARY for p in sorted((ROOT / s).rglob("*.py"))]
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield path.relative_to(ROOT), node


def exempt(path: Path, node) -> bool:
    """The CAD generators (one long recipe of parts each) stand as they are."""
    return str(path) == "assets/categories.py" and node.name.startswith("build_")


def test_no_library_function_is_over_60_lines():
    long = [f"{p}:{n.lineno} {n.name}: {n.end_lineno - n.lineno + 1} lines" for p, n in library_functions()
            if n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES and not exempt(p, n)]
    assert not long, "\n".join(long)


def test_the_library_logs_instead_of_taking_print_callbacks():
    found = [f"{p}:{n.lineno} {n.name}({a.arg})" for p, n in library_functions()
             for a in n.args.args + n.args.kwonlyargs if a.arg in CALLBACK_NAMES]
    assert not found, "\n".join(found)


def test_the_structure_checks_can_fail(tmp_path):
    """Both checks above see what they look for (so they are not vacuous)."""
    src = "def f(x, warn=None):\n" + "    x += 1\n" * 61 + "    return x\n"
    (node,) = [n for n in ast.walk(ast.parse(src)) if isinstance(n, ast.FunctionDef)]
    assert node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES and not exempt(Path("render/x.py"), node)
    assert {a.arg for a in node.args.args} & CALLBACK_NAMES == {"warn"}


@pytest.mark.parametrize("package", ["assets", "render", "data", "train", "evaluate"])
def test_docs_layout_and_the_package_docstring_name_every_module(package):
    """docs/layout.md's entry for the package and its __init__ docstring name all its modules."""
    import re

    doc = ast.get_docstring(ast.parse((ROOT / package / "__init__.py").read_text())) or ""
    lines = (ROOT / "docs" / "layout.md").read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"{package}/"))
    end = next(i for i in range(start + 1, len(lines)) if not lines[i].startswith(" "))
    words = set(re.findall(r"\w+", " ".join(lines[start:end])))
    modules = sorted(p.stem for p in (ROOT / package).glob("*.py") if p.stem != "__init__")
    assert [m for m in modules if f"``{m}``" not in doc] == [], f"{package}/__init__.py does not name them"
    assert [m for m in modules if m not in words] == [], "docs/layout.md does not name them"
