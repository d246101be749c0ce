"""Error frames (the host controller's reports): decoded by the class bits of Linux's
can/error.h, counted per bus, bus-off a fault of every module on that bus."""
import can

from exo_can_driver import can_errors


def error_frame(cls: int, data=bytes(8)) -> can.Message:
    return can.Message(arbitration_id=cls, is_error_frame=True, data=data)


def test_describe_follows_the_kernel_header():
    # values written from include/uapi/linux/can/error.h, not from can_errors' tables
    assert can_errors.describe(error_frame(0x40)) == "bus-off"
    assert can_errors.describe(error_frame(0x04, bytes([0, 0x20, 0, 0, 0, 0, 0, 0]))) == \
        "controller (TX error-passive)"
    assert can_errors.describe(error_frame(0x04, bytes([0, 0x14, 0, 0, 0, 0, 0, 0]))) == \
        "controller (RX warning, RX error-passive)"
    assert can_errors.describe(error_frame(0x28)) == "protocol violation; no ACK"
    assert can_errors.describe(error_frame(0x200, bytes([0, 0, 0, 0, 0, 0, 130, 7]))) == \
        "error counters TX 130 RX 7"
    assert can_errors.describe(error_frame(0x400)) == "unknown error class 0x400"


def test_listener_counts_error_frames_only_and_calls_back_on_bus_off():
    calls = []
    ef = can_errors.ErrorFrames(on_bus_off=lambda: calls.append(1))
    ef.on_message_received(can.Message(arbitration_id=0x40, data=bytes(8)))   # a data frame with id 0x40
    assert ef.count == 0 and not calls
    ef.on_message_received(error_frame(0x04, bytes([0, 0x08, 0, 0, 0, 0, 0, 0])))
    assert (ef.count, ef.bus_off, ef.last, calls) == (1, 0, "controller (TX warning)", [])
    ef.on_message_received(error_frame(0x40))
    assert (ef.count, ef.bus_off, ef.last, calls) == (2, 1, "bus-off", [1])
