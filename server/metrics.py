"""Prometheus metrics of the server (scraped at ``/metrics``)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram


class Metrics:
    """The app's metrics in a registry of their own (so several apps in one process do not collide)."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.http_requests = Counter(
            "pancake_http_requests_total",
            "HTTP requests",
            ["method", "route", "status"],
            registry=self.registry,
        )
        self.http_latency = Histogram(
            "pancake_http_request_seconds", "HTTP request latency (s)", ["route"], registry=self.registry
        )
        self.sessions = Gauge("pancake_sessions", "live game sessions", registry=self.registry)
        self.tick_lag = Histogram(
            "pancake_tick_lag_seconds", "how late a session's physics tick ran (s)", registry=self.registry
        )
        self.pose_apply = Histogram(
            "pancake_pose_apply_seconds",
            "from a pose's arrival in the server to its use as the hand's target (s)",
            buckets=(
                0.0005,
                0.001,
                0.002,
                0.003,
                0.004,
                0.005,
                0.0075,
                0.01,
                0.0125,
                0.015,
                0.0175,
                0.02,
                0.025,
                0.05,
                0.1,
                0.25,
            ),
            registry=self.registry,
        )
        self.session_rtf = Gauge(
            "pancake_session_rtf",
            "simulated over wall-clock time of a playing session (1: real time)",
            ["session"],
            registry=self.registry,
        )
        self.messages = Counter(
            "pancake_ws_messages_total", "WebSocket messages", ["direction", "type"], registry=self.registry
        )
        self.alerts = Counter(
            "pancake_alerts_total", "failure alerts raised", ["segment"], registry=self.registry
        )
