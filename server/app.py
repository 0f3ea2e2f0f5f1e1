"""The FastAPI application: routers, and a lifespan that migrates the database, creates the
first admin, marks sessions a killed server left behind as interrupted, and stops every live
recording cleanly on shutdown."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from server.api import (
    auth,
    calibrations,
    devices,
    exports,
    marks,
    patients,
    sessions,
    shares,
    stream,
    users,
)
from server.api.errors import register as register_errors
from server.devices.registry import make_devices
from server.live.manager import Manager
from server.security import LoginLimiter
from server.services.users import create_user
from server.settings import Settings
from server.storage import models
from server.storage.db import Database, migrate
from server.viewer import routes as viewer_routes
from server.viewer.bridge import ViewerBridge

log = logging.getLogger("maghand")
#: the clinician's pages (static files, no build step), served at / after every router
WEB_DIR = Path(__file__).resolve().parents[1] / "web"
OPEN_ROUTES = ("/api/health", "/api/auth/token")


def ensure_admin(db: Database, username: str | None, password: str | None) -> str | None:
    """With an empty user table, create the first admin from the settings; returns its name."""
    if not username or not password:
        return None
    with db.session() as s:
        if s.scalar(select(func.count()).select_from(models.User)):
            return None
        create_user(s, username, password, "admin")
    return username


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        db = Database(settings.url)
        migrate(db.engine)
        ensure_admin(db, settings.admin_user, settings.admin_password)
        manager = Manager(settings, db, make_devices(settings))
        interrupted = manager.recover()
        if interrupted:
            log.warning("%d recording(s) were left running by a stopped server: interrupted",
                        interrupted)
        app.state.settings, app.state.db, app.state.manager = settings, db, manager
        app.state.login_limiter = LoginLimiter(settings.login_attempts, settings.login_window_s)
        app.state.viewer = ViewerBridge()
        app.state.viewer.start(avoid_port=settings.port)
        try:
            yield
        finally:
            await manager.shutdown()
            app.state.viewer.stop()
            db.close()

    app = FastAPI(title="MagHand", version="0.1.0", lifespan=lifespan,
                  description="Finger joint angles from fingertip magnets: devices, calibration "
                  "wizards, live sessions, exports and reports.")

    @app.get("/api/health", tags=["health"])
    def health() -> dict[str, str]:
        return {"status": "ok"}

    @app.middleware("http")
    async def require_credentials(request: Request, call_next: Any) -> Any:
        """docs/api.md: every /api route but these two answers 401 without credentials, before
        any other check (an unknown id or a bad body reveals nothing)."""
        path = request.url.path
        if path.startswith("/api/") and path not in OPEN_ROUTES and not (
                request.headers.get("authorization", "").lower().startswith("bearer ")):
            return JSONResponse({"detail": "not authenticated"}, status_code=401,
                                headers={"WWW-Authenticate": "Bearer"})
        return await call_next(request)

    @app.exception_handler(RequestValidationError)
    async def invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        """422 with one readable `detail` line naming each bad field."""
        problems = []
        for err in exc.errors():
            where = ".".join(str(p) for p in err.get("loc", ()) if p != "body")
            problems.append(f"{where or 'body'}: {err.get('msg', 'invalid')}")
        return JSONResponse({"detail": "; ".join(problems)}, status_code=422)

    @app.exception_handler(IntegrityError)
    async def conflict(_: Request, exc: IntegrityError) -> JSONResponse:
        """Two requests raced for the same unique value (a user name, a profile version)."""
        log.warning("integrity error: %s", exc.orig)
        return JSONResponse({"detail": "the request conflicts with stored data (it changed "
                             "meanwhile); try again"}, status_code=409)

    register_errors(app)  # the domain errors' statuses

    @app.exception_handler(HTTPException)
    async def http_error(_: Request, exc: HTTPException) -> JSONResponse:
        headers: dict[str, Any] = dict(exc.headers or {})
        return JSONResponse({"detail": exc.detail}, status_code=exc.status_code, headers=headers)

    for module in (auth, users, patients, devices, sessions, marks, stream, exports, shares,
                   calibrations):
        app.include_router(module.router)
    app.include_router(viewer_routes.router)
    web_dir = settings.web_dir or WEB_DIR
    if (web_dir / "index.html").is_file():  # last: /api, /view, /viewer, /docs match first
        app.mount("/", StaticFiles(directory=web_dir, html=True), name="web")
    else:  # a folder without the pages (a typo, the data folder) is never served
        log.warning("no index.html in %s (MAGHAND_WEB_DIR): serving the API only", web_dir)
    return app
