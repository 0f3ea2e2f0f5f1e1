"""The estimator's layers, read from its imports: calibration builds on the shared front end
(estimator.frontend), not on the offline orchestrator, and no estimator module reaches into
the server."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ESTIMATOR = Path(__file__).resolve().parents[2] / "estimator"


def imported(path: Path) -> set[str]:
    """The modules a source file imports, anywhere in it (a function's import counts too);
    `from a import b` gives both 'a' and 'a.b', since b may be a module."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.ImportFrom):  # relative: resolved against the package
            package = path.parent.relative_to(ESTIMATOR.parent).parts
            base = ".".join(package[:len(package) - node.level + 1])
            module = f"{base}.{node.module}" if node.module else base
            names.add(module)
            names.update(f"{module}.{alias.name}" for alias in node.names)
    return names


def sources(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("path", sources(ESTIMATOR / "calibration"), ids=lambda p: p.name)
def test_calibration_does_not_import_the_offline_orchestrator(path: Path) -> None:
    assert "estimator.pipeline" not in imported(path)


@pytest.mark.parametrize("path", sources(ESTIMATOR), ids=lambda p: str(p.relative_to(ESTIMATOR)))
def test_no_estimator_module_imports_the_server(path: Path) -> None:
    assert not any(name == "server" or name.startswith("server.") for name in imported(path))


def test_the_check_sees_imports() -> None:
    """The parse finds what the pipeline itself imports (a check that finds nothing passes)."""
    names = imported(ESTIMATOR / "pipeline.py")
    assert "estimator.frontend" in names and "estimator.calibration.refine" in names
