"""All server settings in one pydantic-settings class, from MAGHAND_* environment variables."""

from __future__ import annotations

import os
import secrets
from functools import cached_property
from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """MAGHAND_DATA_DIR holds the SQLite database and the token-signing key unless
    MAGHAND_DATABASE_URL / MAGHAND_SECRET_KEY say otherwise."""

    model_config = SettingsConfigDict(env_prefix="MAGHAND_", extra="ignore")

    data_dir: Path = Path("maghand-data")
    #: the clinician's pages; default: web/ of the checkout (an installed wheel has none: the
    #: container image copies them and sets MAGHAND_WEB_DIR)
    web_dir: Path | None = None
    database_url: str | None = None
    host: str = "127.0.0.1"
    port: int = 8000
    #: "sim", "replay:FILE" or "ble:NAME"; the simulated glove is always there as well.
    device: str = "sim"
    admin_user: str | None = None
    admin_password: str | None = None
    secret_key: str | None = None
    token_minutes: int = Field(default=12 * 60, ge=1)
    share_minutes_default: int = Field(default=24 * 60, ge=1)
    #: failed logins per user name and client within login_window_s before 429
    login_attempts: int = Field(default=5, ge=1)
    login_window_s: float = Field(default=60.0, gt=0)
    #: the simulated glove: frames per second, speed-up of its clock (tests), seed, sensors
    sim_rate_hz: float = Field(default=100.0, gt=0, le=1000)
    sim_speed: float = Field(default=1.0, gt=0, le=50)
    sim_seed: int = 0
    sim_sensors: int = Field(default=8, ge=4, le=8)
    #: the fingers that wear a magnet on the simulated glove, comma-separated
    sim_fingers: str = "index,middle,ring,pinky"
    replay_speed: float = Field(default=1.0, gt=0)
    #: frames a live estimate may lag behind the device before frames are skipped live
    max_live_lag_frames: int = Field(default=50, ge=1)
    #: raw frames and poses are committed at least this often (s)
    flush_interval_s: float = Field(default=0.25, gt=0, le=1.0)
    #: run the offline re-estimate after a session stops
    final_estimate: bool = True
    lsl: bool = False
    #: how long POST /api/devices/scan listens when the request does not say (s)
    ble_scan_timeout_s: float = Field(default=4.0, ge=0.5, le=30)
    #: "module:callable" returning a server.devices.ble.BleakBackends (a custom or fake radio);
    #: empty: the platform's own bleak backend
    ble_backend: str = ""

    @field_validator("web_dir", mode="before")
    @classmethod
    def _unset_when_empty(cls, value: object) -> object:
        """MAGHAND_WEB_DIR= (empty, as compose's ${X:-} gives) means the default, never the
        working directory."""
        return None if isinstance(value, str) and not value.strip() else value

    @property
    def url(self) -> str:
        """The database URL: MAGHAND_DATABASE_URL, else a SQLite file in the data folder."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'maghand.sqlite3').resolve()}"

    @cached_property
    def signing_key(self) -> str:
        """MAGHAND_SECRET_KEY, else a random key kept in the data folder (tokens survive a
        restart, and each installation has its own)."""
        if self.secret_key:
            return self.secret_key
        path = self.data_dir / "secret.key"
        if not path.exists():
            self.data_dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)  # never readable by others
            with os.fdopen(fd, "w", encoding="utf-8") as out:
                out.write(secrets.token_urlsafe(48))
        return path.read_text(encoding="utf-8").strip()
