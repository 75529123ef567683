"""The FastAPI application: REST for episodes and datasets, health, metrics.

``create_app(settings)`` builds an app around one store; ``pancake serve`` runs it on uvicorn, bound to
127.0.0.1:8000 by default (``--host``/``--port`` to expose it).
"""

from __future__ import annotations

import logging
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request, Response
from fastapi.middleware.cors import CORSMiddleware
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from server.api import episodes, leaderboard, models, pages, session_ws, sessions
from server.live_models import ModelRegistry
from server.metrics import Metrics
from server.sessions import SessionManager
from server.settings import Settings
from server.store import Store
from server.store.model_catalog import ModelCatalog
from server.training_jobs import TrainingJobs
from server.viewer import proxy as viewer_proxy
from sim.episode import software_version

log = logging.getLogger(__name__)

SOFTWARE_VERSION = software_version() or "0+unknown"


def create_app(settings: Settings | None = None) -> FastAPI:
    """The app for ``settings`` (read from the environment when None)."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.store = store = Store.open(settings.store_url())
        log.info("store open", extra={"store": store.engine.url.render_as_string(hide_password=True)})
        catalog = ModelCatalog(store)
        app.state.models = ModelRegistry(catalog, settings.data_dir / "model-cache", settings.models_path())
        app.state.training = TrainingJobs(settings.store_url(), catalog)
        app.state.sessions = SessionManager(settings, store, app.state.metrics, app.state.models)
        await app.state.sessions.start()
        try:
            yield
        finally:
            await app.state.sessions.stop()
            app.state.training.shutdown()
            store.close()

    app = FastAPI(title="pancake-kitchen", version=SOFTWARE_VERSION, lifespan=lifespan)
    app.state.settings = settings
    app.state.metrics = metrics = Metrics()
    origin = f"http://{settings.host}:{settings.port}"
    app.add_middleware(
        CORSMiddleware,
        allow_origins=[origin, *settings.cors_origins],
        allow_methods=["GET", "POST", "DELETE"],
        allow_headers=["Authorization", "Content-Type"],
    )

    @app.middleware("http")
    async def count_requests(request: Request, call_next):
        start = time.perf_counter()
        response = await call_next(request)
        route = request.scope.get("route")
        path = getattr(route, "path", "unmatched")
        metrics.http_requests.labels(request.method, path, str(response.status_code)).inc()
        metrics.http_latency.labels(path).observe(time.perf_counter() - start)
        return response

    @app.get("/healthz", tags=["ops"])
    def healthz(request: Request) -> dict[str, str]:
        """Liveness and store reachability."""
        with request.app.state.store.engine.connect() as connection:
            connection.exec_driver_sql("SELECT 1")
        return {"status": "ok", "version": SOFTWARE_VERSION}

    @app.get("/metrics", tags=["ops"], response_class=Response)
    def prometheus_metrics() -> Response:
        """Prometheus metrics (text exposition format)."""
        return Response(generate_latest(metrics.registry), media_type=CONTENT_TYPE_LATEST)

    app.include_router(episodes.router)
    app.include_router(leaderboard.router)
    app.include_router(models.router)
    app.include_router(pages.router)
    app.include_router(viewer_proxy.router)
    app.include_router(sessions.router)
    app.include_router(session_ws.router)
    return app
