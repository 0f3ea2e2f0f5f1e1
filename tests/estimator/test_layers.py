"""The estimator's layers, read from its imports: calibration builds on the shared front end
(estimator.frontend), not on the offline orchestrator, and no estimator module reaches into
the server."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.imports import ROOT, imported, sources

ESTIMATOR = ROOT / "estimator"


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
