"""The bridges against the real ``pancake serve`` on a loopback port.

The Hydra is a FIFO fed with motion reports (the encoder of ``hydra_reports.py``), its feature
ioctl replaced by a recorder so the mode switches can be checked. Between the bridge and the server
sits a TCP proxy whose connections the test cuts, as a network drop would.
"""

from __future__ import annotations

import io
import os
import threading
from pathlib import Path

import numpy as np
import pytest
from hydra_reports import RawController, encode_report
from live_server import start_server
from polling import wait_for
from session_api import TIMEOUT_S, create_session
from tcp_proxy import TcpProxy

from server.bridges.calibration import DOCK_POSITION, Calibration
from server.bridges.client import ClientConfig, SessionGone
from server.bridges.hid import hidiocsfeature
from server.bridges.hydra import HydraTracker, motion_mode, open_hydra, stream_hydra
from server.bridges.hydra_report import GAMEPAD_MODE_REPORT, MOTION_MODE_REPORT
from server.protocol import DeviceKind, State

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

SERVER_ENV = {"PANCAKE_VIEWER_ENABLED": "0"}
REF = (0.0, -0.30, -0.20)  # m, the controller's reference (docking) pose in the base frame


class FakeHydra(threading.Thread):
    """Writes motion reports into a FIFO at about 100 Hz: the right controller at ``raw`` (m,
    base frame), the sequence counter counting, until stopped."""

    def __init__(self, path: Path) -> None:
        super().__init__(daemon=True, name="fake-hydra")
        self.path = path
        self.raw = REF
        self.halt = threading.Event()

    def run(self) -> None:
        fd = os.open(self.path, os.O_WRONLY)
        try:
            seq = 0
            while not self.halt.wait(0.01):
                os.write(
                    fd, encode_report(seq, RawController(), RawController(position=self.raw, trigger=0.0))
                )
                seq += 1
        except BrokenPipeError:
            return  # the bridge has closed the device, as a program lets go of a hidraw node
        finally:
            os.close(fd)


class BridgeRun(threading.Thread):
    """The Hydra bridge as the CLI runs it (motion mode, reader, client), in a thread."""

    def __init__(self, fifo: Path, config: ClientConfig) -> None:
        super().__init__(daemon=True, name="bridge")
        self.fifo = fifo
        self.config = config
        self.features: list[tuple[int, bytes]] = []
        self.states: list[State] = []
        self.out = io.StringIO()
        self.halt = threading.Event()
        self.error: BaseException | None = None

    def run(self) -> None:
        def ioctl(fd, request, buf):
            self.features.append((request, bytes(buf)))

        tracker = HydraTracker(Calibration(ref_position=REF, ref_quaternion=(1.0, 0.0, 0.0, 0.0)))
        try:
            with open_hydra(self.fifo, ioctl=ioctl) as device, motion_mode(device):
                stream_hydra(
                    device,
                    tracker,
                    self.config,
                    out=self.out,
                    on_message=self._on_message,
                    stop_when=self.halt,
                )
        except BaseException as exc:
            self.error = exc

    def _on_message(self, message) -> None:
        if isinstance(message, State):
            self.states.append(message)

    def hand_reaches(self, target, tolerance: float = 0.015) -> bool:
        """Whether a state shows the hand within ``tolerance`` m of ``target`` before the timeout."""
        return wait_for(
            lambda: (
                bool(self.states)
                and np.linalg.norm(np.subtract(self.states[-1].hand.position, target)) < tolerance
            ),
            TIMEOUT_S,
            0.05,
        )

    def said(self, text: str) -> bool:
        return wait_for(lambda: text in self.out.getvalue(), TIMEOUT_S, 0.05)


def test_the_hand_follows_a_fake_hydra_resumes_after_a_drop_and_a_lost_session_is_reported(tmp_path):
    fifo = tmp_path / "hidraw-fake"
    os.mkfifo(fifo)
    with start_server(tmp_path / "server", env=SERVER_ENV) as server, TcpProxy(server.port) as proxy:
        created = create_session(server.base_url, device="hydra")
        config = ClientConfig(
            server=f"http://127.0.0.1:{proxy.port}",
            session_id=created["session_id"],
            token=created["token"],
            device=DeviceKind.HYDRA,
            backoff_initial_s=0.1,
            backoff_max_s=1.0,
        )
        hydra, bridge = FakeHydra(fifo), BridgeRun(fifo, config)
        bridge.start()
        hydra.start()
        try:
            # 6 cm to the right of the docking pose in the base frame is 6 cm along +x in the kitchen
            hydra.raw = (REF[0] + 0.06, REF[1], REF[2])
            assert bridge.hand_reaches(np.add(DOCK_POSITION, (0.06, 0.0, 0.0))), bridge.out.getvalue()

            proxy.cut()  # the network drops: the bridge reconnects with its token, same session, same episode
            assert bridge.said(f"resumed session {created['session_id']}, episode {created['episode_id']}")
            hydra.raw = (REF[0] - 0.04, REF[1] - 0.05, REF[2] + 0.03)  # left, away from the player, down
            assert bridge.hand_reaches(np.add(DOCK_POSITION, (-0.04, 0.05, -0.03))), bridge.out.getvalue()

            port = server.port
            server.kill9()
            with start_server(tmp_path / "server", env=SERVER_ENV, port=port):
                bridge.join(TIMEOUT_S)  # the restarted server has lost the session: the bridge stops
        finally:
            bridge.halt.set()
            bridge.join(TIMEOUT_S)
            hydra.halt.set()
            hydra.join(TIMEOUT_S)
    assert not bridge.is_alive()
    assert isinstance(bridge.error, SessionGone), bridge.out.getvalue()
    assert "restarted server has lost" in str(bridge.error) and "POST /api/sessions" in str(bridge.error)
    assert "lost or refused" in bridge.out.getvalue()
    # motion mode on at the start, gamepad mode back at the end, even though the bridge failed
    assert bridge.features[0] == (hidiocsfeature(91), MOTION_MODE_REPORT)
    assert bridge.features[-1] == (hidiocsfeature(91), GAMEPAD_MODE_REPORT)
