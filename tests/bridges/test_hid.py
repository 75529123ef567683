"""hidraw discovery in sysfs, the permission message, report framing and the feature ioctl."""

from __future__ import annotations

import os

import pytest
from hydra_reports import RawController, encode_report

from server.bridges import hid
from server.bridges.errors import BridgeError
from server.bridges.hid import HidrawDevice, find_hidraw, hidiocsfeature, list_hidraw, udev_rule
from server.bridges.hydra import motion_mode, open_hydra
from server.bridges.hydra_report import GAMEPAD_MODE_REPORT, MOTION_MODE_REPORT, REPORT_SIZE


def fake_sysfs(root, nodes):
    """``nodes``: name -> (HID_ID, HID_PHYS) written as a hidraw node's device/uevent."""
    for name, (hid_id, phys) in nodes.items():
        device = root / name / "device"
        device.mkdir(parents=True)
        (device / "uevent").write_text(
            f"DRIVER=hid-generic\nHID_ID={hid_id}\nHID_NAME=Test {name}\nHID_PHYS={phys}\nHID_UNIQ=\n"
        )
    return root


def test_find_hidraw_picks_the_hydras_interface_zero(tmp_path):
    root = fake_sysfs(
        tmp_path / "sys",
        {
            "hidraw0": ("0003:0000046D:0000C52B", "usb-0000:00:14.0-1/input2"),  # a receiver
            "hidraw1": ("0003:00001532:00000300", "usb-0000:00:14.0-2/input1"),  # Hydra, interface 1
            "hidraw2": ("0003:00001532:00000300", "usb-0000:00:14.0-2/input0"),  # Hydra, interface 0
        },
    )
    (root / "hidraw3").mkdir()  # no device/uevent: skipped
    assert (
        find_hidraw(0x1532, 0x0300, 0, sys_root=root, dev_root=tmp_path / "dev") == tmp_path / "dev/hidraw2"
    )
    nodes = list_hidraw(root, tmp_path / "dev")
    assert [(n.path.name, n.interface) for n in nodes] == [("hidraw0", 2), ("hidraw1", 1), ("hidraw2", 0)]


def test_no_hydra_lists_what_is_there(tmp_path):
    root = fake_sysfs(tmp_path / "sys", {"hidraw0": ("0003:0000046D:0000C52B", "usb-1/input0")})
    with pytest.raises(BridgeError, match=r"1532:0300 interface 0.*hidraw0 046d:c52b.*--device"):
        find_hidraw(0x1532, 0x0300, 0, sys_root=root)
    with pytest.raises(BridgeError, match="hidraw devices: none"):
        find_hidraw(0x1532, 0x0300, 0, sys_root=tmp_path / "missing")


def test_permission_denied_names_the_udev_rule(tmp_path, monkeypatch):
    def denied(*_args, **_kwargs):
        raise PermissionError(13, "Permission denied")

    # the tests may run as root, for whom a mode-000 node still opens: refuse at the syscall
    monkeypatch.setattr(hid.os, "open", denied)
    with pytest.raises(BridgeError) as info:
        HidrawDevice(tmp_path / "hidraw9", REPORT_SIZE, 0x1532, 0x0300)
    text = str(info.value)
    rule = (
        'SUBSYSTEM=="hidraw", ATTRS{idVendor}=="1532", ATTRS{idProduct}=="0300", MODE="0660", TAG+="uaccess"'
    )
    assert udev_rule(0x1532, 0x0300) == rule
    assert rule in text and "udevadm" in text and "/etc/udev/rules.d/" in text


def test_a_missing_node_says_so(tmp_path):
    with pytest.raises(BridgeError, match="no such device"):
        HidrawDevice(tmp_path / "hidraw9", REPORT_SIZE, 0x1532, 0x0300)


def test_a_fifo_is_cut_into_whole_reports(tmp_path):
    path = tmp_path / "hydra.fifo"
    os.mkfifo(path)
    reports = [encode_report(i, RawController(position=(i * 0.01, 0, 0)), RawController()) for i in range(3)]
    with HidrawDevice(path, REPORT_SIZE, 0x1532, 0x0300) as device:
        writer = os.open(path, os.O_WRONLY)
        try:
            data = b"".join(reports)
            os.write(writer, data[:70])  # one report and a part of the next
            assert device.read_report(timeout=1.0) == reports[0]
            assert device.read_report(timeout=0.05) is None  # the rest has not arrived
            os.write(writer, data[70:])
            assert device.read_report(timeout=1.0) == reports[1]
            assert device.read_report(timeout=1.0) == reports[2]
        finally:
            os.close(writer)


def test_motion_mode_sends_both_feature_reports_even_on_error(tmp_path):
    path = tmp_path / "hydra.fifo"
    os.mkfifo(path)
    sent = []
    device = open_hydra(path, ioctl=lambda fd, request, buf: sent.append((request, bytes(buf))))
    with pytest.raises(KeyboardInterrupt), device, motion_mode(device):
        raise KeyboardInterrupt  # Ctrl-C while streaming
    assert sent == [(hidiocsfeature(91), MOTION_MODE_REPORT), (hidiocsfeature(91), GAMEPAD_MODE_REPORT)]


def test_a_refused_feature_report_is_an_actionable_error(tmp_path):
    path = tmp_path / "not-a-hid.fifo"
    os.mkfifo(path)
    with (
        open_hydra(path) as device,
        pytest.raises(BridgeError, match=r"refused a 91-byte feature report \(ENOTTY"),
    ):
        device.send_feature(MOTION_MODE_REPORT)  # the real ioctl on a FIFO
