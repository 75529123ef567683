"""Game sessions: one worker process per session steps its kitchen in real time.

:mod:`~server.sessions.manager` (in the server process) creates, tracks and ends sessions;
:mod:`~server.sessions.worker` is a session's process (kitchen, recorder, live predictor, viewer);
:mod:`~server.sessions.channel` carries poses, control and outgoing messages between the two.
"""

from server.sessions.manager import Session, SessionLimitError, SessionManager, SessionSpec

__all__ = ["Session", "SessionLimitError", "SessionManager", "SessionSpec"]
