"""Opening the CAN buses, with what to do when it fails (rclpy-free).

python-can reports a missing SocketCAN or interface as a bare OSError ("[Errno 97] Address family
not supported by protocol"); on the exo computer the person setting up needs the command to run.
``open_bus`` raises BusOpenError with one line for each case found here:

- the kernel has no SocketCAN (EAFNOSUPPORT): load the modules, or use the virtual interface;
- no such interface (ENODEV): the adapter, ``ip link``, or the vcan to create for a test bus;
- the interface is down (its IFF_UP flag in /sys/class/net): the ``ip link set ... up`` to run,
  with the configured bitrate for a real CAN interface;
- a real CAN interface set to another bitrate than the parameter file's (``ip -details -json link
  show``, iproute2): the commands that set it. A vcan has no bitrate.
"""
from __future__ import annotations

import errno
import json
import shutil
import socket
import subprocess
from pathlib import Path

import can

IFF_UP = 0x1


class BusOpenError(RuntimeError):
    """A bus could not be opened; the message says why and what to do (one line)."""


def kernel_has_socketcan() -> bool:
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        return True
    except (OSError, AttributeError):
        return False


def _up_command(channel: str, bitrate: int) -> str:
    if channel.startswith("vcan"):
        return f"sudo ip link set {channel} up"
    return f"sudo ip link set {channel} up type can bitrate {bitrate}"


def explain(exc: BaseException, interface: str, channel: str, bitrate: int) -> str | None:
    """The one line for a failure to open ``channel``; None when it is none of the known cases."""
    code = getattr(exc, "errno", None)
    if code is None and isinstance(exc.__cause__, OSError):
        code = exc.__cause__.errno
    if code == errno.EAFNOSUPPORT:
        return (f"{channel}: this kernel has no SocketCAN: load it (sudo modprobe can_raw; for a test bus also "
                f"vcan) or run without hardware with -p interface:=virtual")
    if code == errno.ENODEV:
        make = (f"create it: sudo ip link add dev {channel} type vcan && sudo ip link set {channel} up"
                if channel.startswith("vcan") else "is the adapter plugged in and its driver loaded? (ip link lists "
                "the interfaces)")
        return f"{channel}: no such CAN interface: {make}"
    if code == errno.ENETDOWN:
        return f"{channel} is down: {_up_command(channel, bitrate)}"
    return None


def interface_down(channel: str, sys_net: Path = Path("/sys/class/net")) -> bool:
    """The kernel's interface ``channel`` exists and is not up (False when it cannot tell)."""
    try:
        return not int((sys_net / channel / "flags").read_text(), 16) & IFF_UP
    except (OSError, ValueError):
        return False


def link_bitrate(ip_json: str) -> int | None:
    """The bitrate (bit/s) in ``ip -details -json link show`` output; None when it has none (vcan)."""
    try:
        links = json.loads(ip_json)
        return int(links[0]["linkinfo"]["info_data"]["bittiming"]["bitrate"])
    except (ValueError, LookupError, TypeError):
        return None


def interface_bitrate(channel: str) -> int | None:
    """The kernel's bitrate of CAN interface ``channel`` (None: no iproute2, no such link, a vcan)."""
    ip = shutil.which("ip")
    if ip is None:
        return None
    try:
        out = subprocess.run([ip, "-details", "-json", "link", "show", "dev", channel], capture_output=True,
                             text=True, timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return link_bitrate(out.stdout) if out.returncode == 0 else None


def check_bitrate(channel: str, bitrate: int, actual: int | None) -> None:
    if actual is not None and actual != bitrate:
        raise BusOpenError(f"{channel} runs at {actual} bit/s, the parameter file says {bitrate}: "
                           f"sudo ip link set {channel} down && sudo ip link set {channel} up type can bitrate "
                           f"{bitrate} (or set bitrate in can_driver.yaml to what the modules use)")


def open_bus(interface: str, channel: str, bitrate: int, **kw) -> can.BusABC:
    """``can.Bus`` for ``channel``; BusOpenError with what to do for the known failures."""
    if interface == "socketcan":
        if interface_down(channel):
            raise BusOpenError(f"{channel} is down: {_up_command(channel, bitrate)}")
        check_bitrate(channel, bitrate, interface_bitrate(channel))
    try:
        return can.Bus(interface=interface, channel=channel, bitrate=bitrate, **kw)
    except (OSError, can.CanError) as exc:
        line = explain(exc, interface, channel, bitrate)
        if line is None:
            raise
        raise BusOpenError(line) from None
