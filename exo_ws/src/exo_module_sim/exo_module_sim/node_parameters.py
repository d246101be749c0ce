"""The emulator's own ROS parameters, besides config/can_driver.yaml's (rclpy-free): the module
emulator node's (``EMULATOR``) and those InProcessModules declares on the CAN driver node
(``IN_PROCESS``), with the parsing of their fault texts. Descriptions live here, the one place.
"""
from __future__ import annotations

from exo_common.param_spec import Rule, Spec

from .emulator import FAULT_KINDS, OPTIONS, Fault, check_options


def parse_fault(text: str) -> Fault:
    """'module:kind:at_s' -> Fault (ValueError, one line, if it is not one)."""
    try:
        module, kind, at = text.split(":")
        return Fault(module, kind, float(at))
    except ValueError as exc:
        raise ValueError(f"fault {text!r}: expected 'module:kind:at_s' ({exc})") from None


def parse_inject(text: str) -> tuple[str, str]:
    """'module:kind' -> (module, kind) (ValueError, one line, if it is not one)."""
    try:
        module, kind = text.split(":")
        Fault(module, kind, 0.0)
    except ValueError as exc:
        raise ValueError(f"inject {text!r}: expected 'module:kind' ({exc})") from None
    return module, kind


def parse_options(texts) -> dict:
    """['module:option', ...] -> {module: [option, ...]} (ValueError, one line, for what is not one)."""
    out: dict = {}
    for t in texts:
        if not t:
            continue
        try:
            module, option = t.split(":")
        except ValueError:
            raise ValueError(f"drive option {t!r}: expected 'module:option'") from None
        out.setdefault(module, []).append(option)
    check_options(out)
    return out


def _check_faults(texts) -> None:
    for t in texts:
        if t:
            parse_fault(t)


def _check_inject(text) -> None:
    if text:
        parse_inject(text)


_KINDS = ", ".join(FAULT_KINDS)
INJECT_TEXT = f"'module:kind' injects a fault into an emulated module now (kind: {_KINDS}); settable at run time"

EMULATOR = (
    Spec("seed", 0, "noise seed of the emulated plant", Rule(low=0)),
    Spec("emulate", [""], "names of the modules to emulate; [''] = every module of the parameter file on bus_index"),
    Spec("faults", [""], f"faults to inject, 'module:kind:at_s' with at_s s after the module went OPERATIONAL "
                         f"(kind: {_KINDS}); [''] = none", Rule(check=_check_faults)),
    Spec("inject", "", INJECT_TEXT, Rule(check=_check_inject, settable=True)),
    Spec("drive_options", [""], f"what real drives do that our module does not, 'module:option' (option: "
                                f"{', '.join(OPTIONS)}; emulator.py says what each does); [''] = none",
         Rule(check=parse_options)),
    Spec("bus_index", 0, "the channel (index into channels) this emulator serves", Rule(low=0)),
)

IN_PROCESS = (
    Spec("emulate_modules", False, "emulate the modules in this process on python-can's virtual bus (simulated walk; "
                                   "needs interface:=virtual)"),
    Spec("emulator_seed", 0, "noise seed of the emulated plant", Rule(low=0)),
    Spec("inject", "", INJECT_TEXT, Rule(check=_check_inject, settable=True)),
)
