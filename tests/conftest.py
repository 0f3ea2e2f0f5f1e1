"""Shared fixtures: the sample folders (self-made, and ../shared/data's when present) and the
example rig."""

from __future__ import annotations

import os
from collections.abc import Callable, Generator
from pathlib import Path

import pluggy
import pytest

from estimator.rig import Rig, default_rig
from tests import tiers  # noqa: F401  (registers and loads the Hypothesis profiles)
from tests.samples import Sample, make_ideal4, make_real1

ROOT = Path(__file__).resolve().parents[1]
#: CI lays shared/ beside the checkout; MAGHAND_SHARED points elsewhere when it is not.
SHARED = Path(os.environ.get("MAGHAND_SHARED", ROOT.parent / "shared"))
SOURCES = ["own", "shared"]
#: how many times --fast-limit a fast-tier test's setup may take (a module's shared server,
#: glove or calibration is built once in the first test's setup)
SETUP_ALLOWANCE = 2.0
TIER_MARKERS = ("slow", "accuracy")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--fast-limit", type=float, default=0.0, metavar="SECONDS",
                     help="fail a test without a slow or accuracy marker whose call takes "
                          "longer than this (its setup: twice this); 0: off. `make test` "
                          "sets it")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]
                              ) -> Generator[None, pluggy.Result[pytest.TestReport], None]:
    """The fast tier's promise: an unmarked test that takes longer than --fast-limit fails,
    naming its time and the remedy (make it faster, or mark it)."""
    outcome = yield
    report = outcome.get_result()
    limit = float(item.config.getoption("fast_limit"))
    if not limit or report.when not in ("setup", "call") or not report.passed:
        return
    if any(next(item.iter_markers(m), None) for m in TIER_MARKERS):
        return
    allowed = limit * (SETUP_ALLOWANCE if report.when == "setup" else 1.0)
    if report.duration > allowed:
        report.outcome = "failed"
        report.longrepr = (f"{item.nodeid}: its {report.when} took {report.duration:.1f} s, "
                           f"over the fast tier's {allowed:.0f} s: make it faster, or mark it "
                           "@pytest.mark.slow or @pytest.mark.accuracy")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data, an extra check on data made by another implementation; a fresh clone
    has none, and the tests on it are skipped (their self-made counterparts still run)."""
    path = SHARED / "data"
    if not path.is_dir():
        pytest.skip(f"no shared sample data at {path} (set MAGHAND_SHARED to its parent)")
    return path


def _sample(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory,
            shared_name: str, make: Callable[[Path], Path]) -> Sample:
    if request.param == "shared":
        folder = request.getfixturevalue("shared_data") / shared_name
        return Sample(folder, "shared")
    return Sample(make(tmp_path_factory.mktemp(shared_name)), "own")


@pytest.fixture(scope="session", params=SOURCES)
def ideal4(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Sample:
    """Four magnets, four sensors, the exact rig, no noise: rig.json, test.csv, truth.csv."""
    return _sample(request, tmp_path_factory, "sample-ideal4", make_ideal4)


@pytest.fixture(scope="session", params=SOURCES)
def real1(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Sample:
    """One magnet on a glove with a real glove's errors: rig.json (caliper), figure8.csv,
    gesture.csv, test.csv, truth.csv."""
    return _sample(request, tmp_path_factory, "sample-real1", make_real1)


@pytest.fixture(scope="session")
def example_rig() -> Rig:
    return default_rig()
