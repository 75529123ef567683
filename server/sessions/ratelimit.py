"""A token bucket: how many messages a WebSocket connection may send."""

from __future__ import annotations

import time
from collections.abc import Callable


class TokenBucket:
    """``rate`` tokens per second, at most ``burst`` saved up; each message takes one.

    :meth:`take` says whether a message may pass; :meth:`should_warn` whether to tell the client it
    is being limited (at most once per ``warn_every_s``, so the warnings cannot flood either).
    """

    def __init__(
        self,
        rate: float,
        burst: int,
        warn_every_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not rate > 0 or burst < 1:
            raise ValueError(f"rate must be > 0 and burst >= 1, got rate={rate}, burst={burst}")
        self.rate = rate
        self.burst = float(burst)
        self.warn_every_s = warn_every_s
        self._clock = clock
        self._tokens = float(burst)
        self._last = clock()
        self._warned_at = -float("inf")

    def take(self) -> bool:
        """Take a token if one is left (refilled at ``rate`` since the last call)."""
        now = self._clock()
        self._tokens = min(self.burst, self._tokens + (now - self._last) * self.rate)
        self._last = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False

    def should_warn(self) -> bool:
        """True at most once per ``warn_every_s``."""
        now = self._clock()
        if now - self._warned_at >= self.warn_every_s:
            self._warned_at = now
            return True
        return False
