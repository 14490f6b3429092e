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
