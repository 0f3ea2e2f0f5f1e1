"""The Dockerfile against the project, without a Docker engine: what it copies exists and is
not ignored, its settings are real settings, its entry point is the installed command, the
builder stage's files build the wheel, and that wheel, installed and configured as the image
configures it, serves the pages and passes the image's own health check."""

from __future__ import annotations

import fnmatch
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest
import yaml

from server.cli import main as cli_main
from server.settings import Settings
from tests.server.live_server import free_port

ROOT = Path(__file__).resolve().parents[1]
IGNORED = [line.strip() for line in (ROOT / ".dockerignore").read_text().splitlines()
           if line.strip() and not line.startswith("#")]


@dataclass
class Stage:
    name: str | None
    instructions: list[tuple[str, str]]

    def args(self, keyword: str) -> list[str]:
        return [rest for word, rest in self.instructions if word == keyword]


def stages() -> list[Stage]:
    """The Dockerfile's stages, each as (KEYWORD, arguments) with continuation lines joined."""
    text = (ROOT / "Dockerfile").read_text().replace("\\\n", " ")
    out: list[Stage] = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        word, _, rest = line.partition(" ")
        if word.upper() == "FROM":
            parts = rest.split()
            out.append(Stage(parts[2] if len(parts) > 2 and parts[1].upper() == "AS" else None, []))
        out[-1].instructions.append((word.upper(), rest.strip()))
    return out


def ignored(relative: str) -> bool:
    """Whether .dockerignore leaves this path (or a folder above it) out of the context."""
    parts = relative.split("/")
    prefixes = ["/".join(parts[:i]) for i in range(1, len(parts) + 1)]
    return any(fnmatch.fnmatch(p, pattern) for p in prefixes for pattern in IGNORED)


def copies(stage: Stage) -> list[tuple[list[str], str]]:
    """(sources, destination) of each COPY from the build context."""
    out = []
    for rest in stage.args("COPY"):
        if rest.startswith("--from"):
            continue
        *sources, dest = rest.split()
        out.append((sources, dest))
    return out


def image_env() -> dict[str, str]:
    env: dict[str, str] = {}
    for rest in stages()[-1].args("ENV"):
        for pair in rest.split():
            key, _, value = pair.partition("=")
            env[key] = value
    return env


def test_a_multi_stage_build_that_compiles_only_in_the_builder() -> None:
    builder, *_, final = stages()
    assert builder.name == "builder" and len(stages()) >= 2
    assert any("gcc" in run for run in builder.args("RUN"))
    assert not any("gcc" in run for run in final.args("RUN"))
    assert any(c.startswith("--from=builder") for c in final.args("COPY"))


def test_every_file_the_image_copies_exists_and_is_in_the_context() -> None:
    for stage in stages():
        for sources, _ in copies(stage):
            for source in sources:
                assert (ROOT / source).exists(), f"Dockerfile copies {source}, which does not exist"
                assert not ignored(source), f"Dockerfile copies {source}, which .dockerignore drops"
    assert ignored(".venv") and ignored("estimator/_core/fields.cpython-311-x86_64-linux-gnu.so")
    assert ignored("maghand-data/maghand.sqlite3") and not ignored("server/app.py")


def test_the_entry_point_is_the_installed_command_run_as_a_user() -> None:
    final = stages()[-1]
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    entry = json.loads(final.args("ENTRYPOINT")[-1])
    assert entry == ["maghand"] and "maghand" in scripts
    cmd = json.loads(final.args("CMD")[-1])
    assert cmd[:1] == ["serve"] and cmd[cmd.index("--host") + 1] == "0.0.0.0"
    with pytest.raises(SystemExit) as done:  # the command line takes these arguments
        cli_main([*cmd, "--help"])
    assert done.value.code == 0
    user = final.args("USER")[-1]
    assert user not in ("root", "0")
    assert any(f"useradd --system --create-home --uid 10001 {user}" in r for r in final.args("RUN"))


def test_the_images_settings_are_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    env = image_env()
    compose = yaml.safe_load((ROOT / "docs" / "docker-compose.yml").read_text())
    app_env = compose["services"]["maghand"]["environment"]
    fields = {f"MAGHAND_{name.upper()}" for name in Settings.model_fields}
    named = [k for k in [*env, *app_env] if k.startswith("MAGHAND_")]
    assert named and set(named) <= fields, f"not settings: {set(named) - fields}"
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    settings = Settings()
    assert str(settings.data_dir) in json.loads(stages()[-1].args("VOLUME")[-1])
    assert stages()[-1].args("EXPOSE") == [str(settings.port)]
    assert settings.host == "0.0.0.0" and settings.web_dir == Path("/opt/maghand/web")
    assert any(dest == str(settings.web_dir) for _, dest in copies(stages()[-1]))
    assert app_env["MAGHAND_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert compose["services"]["maghand"]["build"]["context"] == ".."
    assert "service_healthy" in json.dumps(compose["services"]["maghand"]["depends_on"])


def health_check_command() -> list[str]:
    rest = stages()[-1].args("HEALTHCHECK")[-1]
    return list(json.loads(rest[rest.index("CMD") + 3:].strip()))


@pytest.mark.slow
def test_the_wheel_the_builder_makes_serves_and_passes_the_health_check(tmp_path: Path) -> None:
    """Build the wheel from only what the builder stage copies, install it away from the
    checkout, run its `maghand` with the image's environment, and run the image's HEALTHCHECK."""
    context = tmp_path / "context"
    for sources, _ in copies(stages()[0]):
        for source in sources:
            src = ROOT / source
            if src.is_dir():
                shutil.copytree(src, context / source,
                                ignore=lambda d, names: [n for n in names if ignored(
                                    str((Path(d) / n).relative_to(ROOT)))])
            else:
                context.mkdir(exist_ok=True)
                shutil.copy2(src, context / source)
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                            "-q", "-w", str(tmp_path / "wheels"), str(context)],
                           capture_output=True, text=True, check=False)
    assert built.returncode == 0, built.stderr[-3000:]
    site = tmp_path / "site"
    wheel = next((tmp_path / "wheels").glob("maghand-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(site), str(wheel)], check=True)
    assert list((site / "estimator" / "_core").glob("fields*.so")), "the wheel lacks the compiled core"
    web = tmp_path / "opt-web"
    shutil.copytree(ROOT / "web", web)
    index = web / "index.html"
    index.write_text(index.read_text().replace("<head>", "<head><!-- image web dir -->", 1))

    port = free_port()
    env = {**os.environ, **image_env(), "PYTHONPATH": str(site), "MAGHAND_DATA_DIR": str(tmp_path / "data"),
           "MAGHAND_WEB_DIR": str(web), "MAGHAND_PORT": str(port), "MAGHAND_ADMIN_USER": "admin",
           "MAGHAND_ADMIN_PASSWORD": "admin-password-1", "MAGHAND_SIM_SENSORS": "4"}
    entry = json.loads(stages()[-1].args("ENTRYPOINT")[-1])
    cmd = json.loads(stages()[-1].args("CMD")[-1])
    where = subprocess.run([sys.executable, "-c", "import server; print(server.__file__)"], env=env,
                           cwd=tmp_path, capture_output=True, text=True, check=True)
    assert where.stdout.startswith(str(site)), "the server must come from the installed wheel"
    log = (tmp_path / "server.log").open("wb")
    proc = subprocess.Popen([str(site / "bin" / entry[0]), *cmd], env=env, cwd=tmp_path,
                            stdout=log, stderr=subprocess.STDOUT)
    check = health_check_command()
    check[0] = sys.executable  # the image's python, here the one the wheel was installed for
    try:
        deadline = time.monotonic() + 60
        while subprocess.run(check, env=env, capture_output=True, check=False).returncode != 0:
            assert proc.poll() is None, (tmp_path / "server.log").read_text()[-3000:]
            assert time.monotonic() < deadline, "the health check never passed"
            time.sleep(0.5)
        page = httpx.get(f"http://127.0.0.1:{port}/", timeout=10)
        assert page.status_code == 200 and "<!-- image web dir -->" in page.text
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
    assert subprocess.run(check, env=env, capture_output=True, check=False).returncode != 0
