"""Who writes an episode, and whether that writer is still alive.

An episode left ``in_progress`` by a process that has died must be marked ``aborted`` at the
next start-up, but one still being written by a live process (another worker, another server
on the same shared store) must be left alone. On the writer's own host the process table
answers exactly (the pid and its start time, so a reused pid is not mistaken for the writer);
for a writer on another host only its heartbeat can tell.
"""

from __future__ import annotations

import os
import socket
from dataclasses import dataclass
from datetime import datetime, timedelta


@dataclass(frozen=True)
class WriterIdentity:
    """A process identity: host name, pid and the process's start time (from /proc, if any)."""

    host: str
    pid: int
    process_start: str | None


def _proc_stat(pid: int) -> list[str] | None:
    """Fields 3 onwards of /proc/<pid>/stat (Linux), or None where there is no such entry."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as stat:
            # The command name (field 2) may contain spaces; fields after the closing ')' are fixed.
            return stat.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def _process_start(pid: int) -> str | None:
    """The start time of ``pid`` in clock ticks since boot (Linux), or None where /proc lacks it."""
    fields = _proc_stat(pid)
    return fields[19] if fields and len(fields) > 19 else None  # field 22 of stat(5): starttime


def current_writer() -> WriterIdentity:
    """The identity of this process."""
    pid = os.getpid()
    return WriterIdentity(host=socket.gethostname(), pid=pid, process_start=_process_start(pid))


def writer_is_alive(
    writer: WriterIdentity, heartbeat_at: datetime | None, now: datetime, stale_after: timedelta
) -> bool:
    """Whether the episode's writer may still be writing it.

    Same host: alive exactly when a process with that pid exists and started at the same time.
    Other host: alive while its last heartbeat is younger than ``stale_after``.
    """
    if writer.host == socket.gethostname():
        try:
            os.kill(writer.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass  # exists, owned by another user
        fields = _proc_stat(writer.pid)
        if fields and fields[0] in ("Z", "X"):  # killed, not yet reaped by its parent
            return False
        started = _process_start(writer.pid)
        return writer.process_start is None or started is None or started == writer.process_start
    return heartbeat_at is not None and now - heartbeat_at < stale_after
