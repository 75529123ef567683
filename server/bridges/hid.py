"""Linux hidraw I/O: ioctl numbers, device discovery in sysfs, and a report reader.

A hidraw node (``/dev/hidrawN``) is one HID interface of a USB device: each ``read`` returns one
input report, and ``ioctl(HIDIOCSFEATURE(len))`` sends a feature report (its first byte is the report
number, 0 for devices without numbered reports). The ioctl numbers come from the kernel's
``_IOC`` macro (``include/uapi/asm-generic/ioctl.h``, the layout of x86, ARM and RISC-V):

    bits 0-7 nr | bits 8-15 type | bits 16-29 size | bits 30-31 direction (1 write, 2 read)

and ``include/uapi/linux/hidraw.h``: ``HIDIOCSFEATURE(len) = _IOC(_IOC_WRITE|_IOC_READ, 'H', 0x06, len)``.

A FIFO given as the device (recorded or synthetic reports) is read as a byte stream cut into
reports of the expected size, since a pipe keeps no report boundaries.
"""

from __future__ import annotations

import errno
import fcntl
import os
import select
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from server.bridges.errors import BridgeError

IOC_NRBITS, IOC_TYPEBITS, IOC_SIZEBITS = 8, 8, 14
IOC_NRSHIFT = 0
IOC_TYPESHIFT = IOC_NRSHIFT + IOC_NRBITS
IOC_SIZESHIFT = IOC_TYPESHIFT + IOC_TYPEBITS
IOC_DIRSHIFT = IOC_SIZESHIFT + IOC_SIZEBITS
IOC_WRITE, IOC_READ = 1, 2

SYS_HIDRAW = Path("/sys/class/hidraw")
"""Where the kernel lists hidraw nodes; ``<node>/device/uevent`` names the HID device behind each."""

Ioctl = Callable[[int, int, bytearray], object]
"""``fcntl.ioctl``'s shape, injectable so that tests can observe the feature reports sent."""


def ioc(direction: int, type_char: str, nr: int, size: int) -> int:
    """The kernel's ``_IOC(dir, type, nr, size)``: an ioctl request number."""
    if not 0 <= size < 1 << IOC_SIZEBITS:
        raise ValueError(f"ioctl argument size {size} does not fit in {IOC_SIZEBITS} bits")
    return (
        (direction << IOC_DIRSHIFT)
        | (ord(type_char) << IOC_TYPESHIFT)
        | (nr << IOC_NRSHIFT)
        | (size << IOC_SIZESHIFT)
    )


def hidiocsfeature(length: int) -> int:
    """``HIDIOCSFEATURE(length)``: send a feature report of ``length`` bytes (report number first)."""
    return ioc(IOC_WRITE | IOC_READ, "H", 0x06, length)


def udev_rule(vendor_id: int, product_id: int) -> str:
    """The udev rule that lets the logged-in user open the device's hidraw nodes."""
    return (
        f'SUBSYSTEM=="hidraw", ATTRS{{idVendor}}=="{vendor_id:04x}", '
        f'ATTRS{{idProduct}}=="{product_id:04x}", MODE="0660", TAG+="uaccess"'
    )


@dataclass(frozen=True)
class HidrawNode:
    """A hidraw node and the HID device behind it (from its sysfs ``uevent``)."""

    path: Path  # /dev/hidrawN
    vendor_id: int
    product_id: int
    interface: int | None  # USB interface number (HID_PHYS ".../inputN"), None if not USB
    name: str


def _parse_uevent(text: str) -> dict[str, str]:
    return dict(line.split("=", 1) for line in text.splitlines() if "=" in line)


def list_hidraw(sys_root: Path = SYS_HIDRAW, dev_root: Path = Path("/dev")) -> list[HidrawNode]:
    """Every hidraw node whose uevent names a HID device (``HID_ID=bus:vendor:product``), sorted."""
    nodes = []
    if not sys_root.is_dir():
        return nodes
    for entry in sorted(sys_root.iterdir()):
        try:
            info = _parse_uevent((entry / "device" / "uevent").read_text())
            _bus, vendor, product = info["HID_ID"].split(":")
            vendor_id, product_id = int(vendor, 16), int(product, 16)
        except (OSError, KeyError, ValueError):
            continue  # a node without a readable HID uevent is not one we can use
        phys = info.get("HID_PHYS", "")
        tail = phys.rsplit("/input", 1)
        interface = int(tail[1]) if len(tail) == 2 and tail[1].isdigit() else None
        nodes.append(
            HidrawNode(dev_root / entry.name, vendor_id, product_id, interface, info.get("HID_NAME", ""))
        )
    return nodes


def find_hidraw(
    vendor_id: int,
    product_id: int,
    interface: int,
    sys_root: Path = SYS_HIDRAW,
    dev_root: Path = Path("/dev"),
) -> Path:
    """The hidraw node of USB ``vendor_id:product_id`` interface ``interface``; :class:`BridgeError`
    lists what was found when it is not there."""
    nodes = list_hidraw(sys_root, dev_root)
    for node in nodes:
        if (node.vendor_id, node.product_id, node.interface) == (vendor_id, product_id, interface):
            return node.path
    seen = (
        ", ".join(f"{n.path.name} {n.vendor_id:04x}:{n.product_id:04x} ({n.name})" for n in nodes) or "none"
    )
    raise BridgeError(
        f"no hidraw device {vendor_id:04x}:{product_id:04x} interface {interface} found "
        f"(hidraw devices: {seen}); plug the device in, or name its node with --device /dev/hidrawN"
    )


class HidrawDevice:
    """An open hidraw node (or a FIFO standing in for one) that reads fixed-size input reports.

    ``ioctl`` defaults to :func:`fcntl.ioctl`; ``vendor_id``/``product_id`` only shape the
    permission error's udev rule.
    """

    def __init__(
        self, path: Path, report_size: int, vendor_id: int, product_id: int, ioctl: Ioctl = fcntl.ioctl
    ) -> None:
        self.path = Path(path)
        self.report_size = report_size
        self._ioctl = ioctl
        try:
            # O_RDWR: feature reports need a writable node; on a FIFO it also means no EOF when a
            # writer goes away, which is what a device does too (it just stops reporting).
            self._fd = os.open(self.path, os.O_RDWR | os.O_NONBLOCK)
        except PermissionError:
            raise BridgeError(
                f"permission denied opening {self.path}. Allow your user to open the device with a udev "
                f"rule: put the line\n  {udev_rule(vendor_id, product_id)}\ninto "
                f"/etc/udev/rules.d/99-pancake-hid.rules, run 'sudo udevadm control --reload-rules && "
                f"sudo udevadm trigger', then unplug and replug the device"
            ) from None
        except FileNotFoundError:
            raise BridgeError(f"{self.path}: no such device; is it plugged in?") from None
        self._stream = stat.S_ISFIFO(os.fstat(self._fd).st_mode)
        self._buffer = b""

    def send_feature(self, report: bytes) -> None:
        """Send one feature report (``report[0]`` is the report number)."""
        buf = bytearray(report)
        try:
            self._ioctl(self._fd, hidiocsfeature(len(buf)), buf)
        except OSError as exc:
            raise BridgeError(
                f"{self.path}: the device refused a {len(buf)}-byte feature report "
                f"({errno.errorcode.get(exc.errno or 0, exc.errno)}: {exc.strerror}); is it the right node?"
            ) from None

    def read_report(self, timeout: float) -> bytes | None:
        """The next input report, or None when none arrived within ``timeout`` s.

        From a hidraw node, one read is one report of whatever length the device sent (the caller
        checks it); from a FIFO, exactly ``report_size`` bytes.
        """
        while not self._stream or len(self._buffer) < self.report_size:
            ready, _, _ = select.select([self._fd], [], [], timeout)
            if not ready:
                return None
            try:
                chunk = os.read(self._fd, 4096 if self._stream else 256)
            except BlockingIOError:
                continue
            except OSError as exc:
                raise BridgeError(
                    f"{self.path}: read failed ({exc.strerror}); was the device unplugged?"
                ) from None
            if not self._stream:
                return chunk
            self._buffer += chunk
        report, self._buffer = self._buffer[: self.report_size], self._buffer[self.report_size :]
        return report

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> HidrawDevice:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
