"""The firmware's C side for the Python suite: its vector tool built with the host compiler
(`make -C firmware vector-tool`) and driven line by line over a pipe."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
#: the LIS3MDL's datasheet sensitivities (LSB per gauss) for range codes 0..3, independent of
#: the firmware's own table
LIS3MDL_LSB_PER_GAUSS = (6842, 3421, 2281, 1711)


class VectorTool:
    """One running `vector_tool`: each request is one line in, one line out (vector_tool.c)."""

    def __init__(self, path: Path) -> None:
        self._proc = subprocess.Popen([str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True)

    def ask(self, line: str) -> str:
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._proc.stdin.write(line + "\n")
        self._proc.stdin.flush()
        return self._proc.stdout.readline().strip()

    def close(self) -> None:
        if self._proc.stdin is not None:
            self._proc.stdin.close()
        self._proc.wait(timeout=10)


@pytest.fixture(scope="session")
def vector_tool_path() -> Path:
    done = subprocess.run(["make", "-s", "-C", str(FIRMWARE), "vector-tool"], capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0, f"building firmware/build/vector_tool failed:\n{done.stderr}"
    return FIRMWARE / "build" / "vector_tool"


@pytest.fixture()
def firmware(vector_tool_path: Path) -> Iterator[VectorTool]:
    tool = VectorTool(vector_tool_path)
    yield tool
    tool.close()
