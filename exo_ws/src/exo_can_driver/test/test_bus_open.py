"""Opening a bus that is not there: one line with what to do (exo_can_driver.bus_open)."""
import errno

import pytest

from exo_can_driver import bus_open, config, driver


@pytest.mark.parametrize("code,channel,says", [
    (errno.EAFNOSUPPORT, "can0", "this kernel has no SocketCAN: load it (sudo modprobe can_raw"),
    (errno.ENODEV, "can0", "can0: no such CAN interface: is the adapter plugged in"),
    (errno.ENODEV, "vcan0", "create it: sudo ip link add dev vcan0 type vcan && sudo ip link set vcan0 up"),
    (errno.ENETDOWN, "can0", "can0 is down: sudo ip link set can0 up type can bitrate 1000000"),
])
def test_the_known_failures_are_explained(code, channel, says):
    line = bus_open.explain(OSError(code, "x"), "socketcan", channel, 1000000)
    assert says in line and "\n" not in line


def test_an_unknown_failure_is_not_hidden():
    assert bus_open.explain(OSError(errno.EPERM, "x"), "socketcan", "can0", 1000000) is None


def test_a_down_interface_is_seen_in_sysfs(tmp_path):
    (tmp_path / "can0").mkdir()
    (tmp_path / "can0" / "flags").write_text("0x80\n")    # IFF_NOARP, not IFF_UP
    assert bus_open.interface_down("can0", tmp_path)
    (tmp_path / "can0" / "flags").write_text("0xc1\n")
    assert not bus_open.interface_down("can0", tmp_path)
    assert not bus_open.interface_down("can9", tmp_path)   # not there: open says so


def test_the_driver_on_a_bus_that_is_not_there_says_what_to_do():
    """On this kernel: no SocketCAN (this VM) or no interface of that name (the exo computer)."""
    cfg = config.load(interface="socketcan", channels=["exonone0"])
    with pytest.raises(driver.DriverError) as exc:
        driver.CanDriver(cfg)
    want = ("this kernel has no SocketCAN" if not bus_open.kernel_has_socketcan()
            else "exonone0: no such CAN interface")
    assert want in str(exc.value) and "Errno" not in str(exc.value)


IP_CAN0 = ('[{"ifname":"can0","flags":["NOARP","UP","LOWER_UP"],"linkinfo":{"info_kind":"can","info_data":'
           '{"state":"ERROR-ACTIVE","bittiming":{"bitrate":500000,"sample_point":"0.875"}}}}]')
IP_VCAN0 = '[{"ifname":"vcan0","flags":["NOARP","UP","LOWER_UP"],"linkinfo":{"info_kind":"vcan"}}]'


def test_a_bitrate_other_than_the_files_is_refused_with_the_commands():
    assert bus_open.link_bitrate(IP_CAN0) == 500000
    assert bus_open.link_bitrate(IP_VCAN0) is None and bus_open.link_bitrate("") is None
    with pytest.raises(bus_open.BusOpenError, match=r"can0 runs at 500000 bit/s, the parameter file says 1000000: "
                                                    r"sudo ip link set can0 down && sudo ip link set can0 up type can "
                                                    r"bitrate 1000000"):
        bus_open.check_bitrate("can0", 1000000, bus_open.link_bitrate(IP_CAN0))
    bus_open.check_bitrate("vcan0", 1000000, bus_open.link_bitrate(IP_VCAN0))   # a vcan has no bitrate
