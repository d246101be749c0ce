"""The boot-time SDO configuration of one CiA 402 drive, by its drive profile (rclpy-free).

``configure(m, node, cfg)`` checks the identity (0x1018) and scaling (0x608F, 0x6091) the profile
and parameter file give, writes the torque limits, mode, SYNC period and heartbeat producer, sets
up the host-silence protection the profile names (drive_profile: RPDO deadline monitoring 0x1400:5,
heartbeat consumer 0x1016, a vendor watchdog) and the PDO maps -- written where the profile says
``remap`` and the drive takes them, else read from the drive and checked -- and returns the codecs
the cycle uses. Every SDO abort is reported with the module, the object (index:sub and its EDS
name) and the abort code in words (``DriverError``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import canopen

from . import drive_profile as dp
from .cia402 import MODES
from .network import PdoCodec

log = logging.getLogger(__name__)

#: abort codes with which a drive refuses to have a PDO remapped (its mapping is fixed)
MAPPING_REFUSED = (0x06010002, 0x06040041, 0x06040043, 0x06040047, 0x08000020, 0x08000022)
#: the RPDO1 objects the driver writes (controlword, target torque, target position)
RPDO_WRITTEN = (dp.CONTROLWORD, dp.TARGET_TORQUE, dp.TARGET_POSITION)
PDO_NOT_VALID, RTR_NOT_ALLOWED = 0x80000000, 0x40000000   # COB-ID bits 31, 30 (CiA 301)


class DriverError(RuntimeError):
    """A step of the driver failed; the message says which module, what and what to do."""


@dataclass
class Setup:
    """What the cycle needs of a configured drive: the RPDO1 codec, per TPDO (number -> (codec,
    sent every SYNC)), and the notes worth a warning (a protection the drive refused, a fixed map)."""
    rpdo: PdoCodec
    tpdos: dict
    notes: list = field(default_factory=list)


def object_name(od, index: int, sub: int | None) -> str:
    """'0x1016:01 (Consumer heartbeat time 1)' from the EDS ``od``; the index alone if unknown."""
    where = f"0x{index:04X}:{sub or 0:02X}"
    try:
        obj = od[index]
        name = obj[sub].name if sub is not None and hasattr(obj, "subindices") else obj.name
    except KeyError:
        return f"{where} (not in the EDS)"
    return f"{where} ({name})"


class SdoTrail:
    """Remembers the object of the last SDO transfer of a node's client, whoever started it (our
    steps or canopen's PDO read/save): an abort then names the object that was refused."""

    def __init__(self, sdo):
        self.last = (0, None, "access")
        upload, download = sdo.upload, sdo.download

        def traced_upload(index, subindex):
            self.last = (index, subindex, "read")
            return upload(index, subindex)

        def traced_download(index, subindex, data, force_segment=False):
            self.last = (index, subindex, "write")
            return download(index, subindex, data, force_segment)
        sdo.upload, sdo.download = traced_upload, traced_download


def abort_words(exc: canopen.SdoAbortedError) -> str:
    return f"abort code 0x{exc.code:08X}: {canopen.SdoAbortedError.CODES.get(exc.code, 'unknown abort code')}"


def refused(m, node, trail: SdoTrail, exc: canopen.SdoAbortedError) -> str:
    index, sub, verb = trail.last
    return (f"{m.name} (node {m.node_id}): SDO {verb} of {object_name(node.object_dictionary, index, sub)} refused "
            f"({abort_words(exc)})")


def configure(m, node, cfg, trail: SdoTrail) -> Setup:
    """Configure the drive of module ``m`` (config.ModuleConfig) through ``node`` (BaseNode402);
    DriverError naming the module and the object for whatever fails."""
    try:
        return _configure(m, node, cfg, trail)
    except canopen.SdoAbortedError as exc:
        raise DriverError(refused(m, node, trail, exc) + f"; is it the drive profile {m.profile.name} describes "
                          f"({m.profile.eds.name})?") from None
    except canopen.SdoCommunicationError as exc:
        index, sub, verb = trail.last
        raise DriverError(f"{m.name} (node {m.node_id}): no SDO answer to the {verb} of "
                          f"{object_name(node.object_dictionary, index, sub)} ({exc}); check the wiring and that "
                          f"nothing else uses node id {m.node_id}") from None


def _configure(m, node, cfg, trail: SdoTrail) -> Setup:
    prof, sdo = m.profile, node.sdo
    for sub, what, want in ((1, "vendor id", prof.vendor_id), (2, "product code", prof.product_code)):
        got = sdo[0x1018][sub].raw
        if want is not None and got != want:
            raise DriverError(f"{m.name} (node {m.node_id}): identity 0x1018 {what} is 0x{got:08X}, drive profile "
                              f"{prof.name} says 0x{want:08X}: another device on node id {m.node_id}, or the wrong "
                              "modules.profile")
    inc = sdo[0x608F][1].raw / max(1, sdo[0x608F][2].raw)
    ratio = sdo[0x6091][1].raw / max(1, sdo[0x6091][2].raw)
    if inc != m.scaling.encoder_increments or ratio != m.scaling.gear_ratio:
        raise DriverError(f"{m.name}: module reports {inc:g} increments/rev and gear {ratio:g}:1, the "
                          f"parameter file says {m.scaling.encoder_increments} and "
                          f"{m.scaling.gear_ratio:g}:1; fix modules.encoder_increments/gear_ratio")
    sdo[0x6076].raw = int(round(m.scaling.rated_torque_Nm * 1000))
    sdo[0x6072].raw = int(round(1000 * m.max_torque_Nm / m.scaling.rated_torque_Nm))
    sdo[0x6060].raw = MODES[cfg.mode]
    sdo[0x1006].raw = int(round(cfg.sync_period_s * 1e6))
    sdo[0x1017].raw = int(round(cfg.module_heartbeat_s * 1000))
    notes = []
    rpdo = _map(m, node, cfg, trail, node.rpdo[1], "RPDO1", prof.rpdo_mapping, notes)
    if rpdo is None:
        raise DriverError(f"{m.name} (node {m.node_id}): the drive maps nothing into RPDO1 and refused its mapping; "
                          "the driver has no way to command it")
    missing = [i for i in prof.need_rpdo(cfg.mode) if i not in rpdo.indices]
    foreign = [i for i in rpdo.indices if i not in RPDO_WRITTEN]
    if missing or foreign:
        raise DriverError(f"{m.name} (node {m.node_id}): RPDO1 maps {_list(rpdo.indices)}: "
                          + (f"lacks {_list(missing)}, which {cfg.mode} needs" if missing else
                             f"{_list(foreign)} is not an object the driver writes ({_list(RPDO_WRITTEN)})"))
    tpdos = {}
    for n in (1, 2):
        codec = _map(m, node, cfg, trail, node.tpdo[n], f"TPDO{n}", prof.tpdo_mapping, notes)
        if codec is not None and codec.size:
            tpdos[n] = codec
    carried = {i for c in tpdos.values() for i in c.indices}
    lacking = [i for i in prof.need_tpdo() if i not in carried]
    if lacking:
        raise DriverError(f"{m.name} (node {m.node_id}): the TPDOs map {', '.join(_list(c.indices) for c in tpdos.values())}"
                          f": {_list(lacking)} missing, which the cycle reads every SYNC")
    # after the maps: canopen's save() writes the RPDO's event timer as it read it from the EDS
    notes += _host_silence(m, node, cfg, trail)
    return Setup(rpdo, {n: (c, _every_sync(prof, c.indices)) for n, c in tpdos.items()}, notes)


def _every_sync(prof, indices) -> bool:
    """A TPDO carrying any of what the cycle reads every SYNC is sent every SYNC (else on the
    divided SYNC: torque, error code, temperature)."""
    return any(i in indices for i in prof.need_tpdo())


def _list(indices) -> str:
    return "[" + ", ".join(f"0x{i:04X}" for i in indices) + "]"


def _host_silence(m, node, cfg, trail: SdoTrail) -> list:
    """Every protection of the profile's host_silence the drive takes; DriverError if it takes none."""
    sdo, taken, refusals = node.sdo, [], []
    ms = int(round(cfg.command_timeout_s * 1000))
    for means in m.profile.host_silence:
        try:
            if means == dp.RPDO_EVENT_TIMER:
                sdo[0x1400][5].raw = ms
            elif means == dp.HEARTBEAT_CONSUMER:
                sdo[0x1016][1].raw = (cfg.host_node_id << 16) | int(round(cfg.heartbeat_timeout_s * 1000))
            else:
                sdo[means].raw = ms
            taken.append(means)
        except canopen.SdoAbortedError as exc:
            refusals.append(refused(m, node, trail, exc))
    if not taken:
        raise DriverError(f"{m.name} (node {m.node_id}): refused: the drive takes none of its profile's host-silence "
                          f"protections ({'; '.join(refusals)}): the motors must stop when the host goes silent")
    notes = [f"{r}: protected by {', '.join(map(_means, taken))}" for r in refusals]
    if taken == [dp.HEARTBEAT_CONSUMER]:
        notes.append(f"{m.name}: only the heartbeat consumer watches the host: a host that hangs while the kernel "
                     "still sends its heartbeat is not caught")
    return notes


def _means(means) -> str:
    return {dp.RPDO_EVENT_TIMER: "RPDO deadline monitoring (0x1400:05)",
            dp.HEARTBEAT_CONSUMER: "heartbeat consumer (0x1016)"}.get(means) or f"0x{means:04X}"


def _map(m, node, cfg, trail, pdo_map, name, policy, notes) -> PdoCodec | None:
    """One PDO: remapped to the profile's objects, or the drive's own map read (fixed, or a remap
    the drive refused) with its transmission type set; -> its codec (None: the drive has no such PDO)."""
    objs = m.profile.pdos.get(name, ())
    if name.startswith("TPDO"):
        ttype = 1 if not objs or _every_sync(m.profile, objs) else cfg.tpdo2_divider
    else:
        ttype = 1
    if policy == "remap" and objs:
        pdo_map.read(from_od=True)
        pdo_map.clear()
        for index in objs:
            pdo_map.add_variable(index)
        pdo_map.trans_type = ttype
        pdo_map.enabled = True
        try:
            pdo_map.save()
            return PdoCodec(pdo_map)
        except canopen.SdoAbortedError as exc:
            if exc.code not in MAPPING_REFUSED:
                raise
            notes.append(f"{refused(m, node, trail, exc)}: using the drive's own {name} mapping")
    pdo_map.read(from_od=False)   # the drive's map, by SDO
    if not len(pdo_map.map):
        return None
    if name.startswith("TPDO") and not _every_sync(m.profile, [v.index for v in pdo_map.map]):
        ttype = cfg.tpdo2_divider
    com = pdo_map.com_record
    cob_id = pdo_map.cob_id | (0 if pdo_map.rtr_allowed else RTR_NOT_ALLOWED)
    if pdo_map.trans_type != ttype or not pdo_map.enabled:
        com[1].raw = cob_id | PDO_NOT_VALID   # CiA 301: the transmission type changes while invalid
        if pdo_map.trans_type != ttype:
            com[2].raw = ttype
        com[1].raw = cob_id
    pdo_map.trans_type, pdo_map.enabled = ttype, True
    pdo_map.subscribe()
    log.info("%s: %s as the drive maps it: %s", m.name, name, _list(v.index for v in pdo_map.map))
    return PdoCodec(pdo_map)
