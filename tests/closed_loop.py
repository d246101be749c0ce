"""The demo's closed loop in simulated time (no bus, no ROS, no clock): test equipment.

The model's reference stream (exo_model.reference_stream, load "suspended" as the demo) sampled by
the controller's update (exo_control.controller, a graph profile's gains) at every SYNC, the
module emulator's plant (exo_module_sim.plant.LegPlant, one per leg) integrated between SYNCs.
The timing is the emulator's: the command computed from the state of SYNC k is latched at SYNC
k+1 and held until SYNC k+2 (one period of delay plus the hold), so what the rate does to the
loop is here without what a busy machine adds (``stalls`` adds late SYNCs). Deterministic.
Measured against the demo on the bus: the simulation profile at 250 Hz gives hips 0.8-0.9,
knees 1.9 deg RMS here, the demo's CAN-log figures 0.74-0.76 and 1.72-1.83 deg; the guest
profile's earlier gains at 25 Hz knees 16-19 deg here, 15-18 deg in the UML guest's soaks.
"""
from __future__ import annotations

import numpy as np
from exo_common import contract, profile
from exo_control import params as control_params
from exo_control.controller import Controller
from exo_control.trajectory import Chunk
from exo_model import params as model_params
from exo_model.gait import cadence_at
from exo_model.reference_stream import ReferenceStream
from exo_model.walk import WalkReference
from exo_module_sim.plant import LegPlant, ModuleDrive

T0 = 1000.0   # s, the simulated clock's origin (any clock: the reference and the cycle share it)


def control_parameters(graph_profile: str, kp=None, kd=None) -> dict:
    cp = control_params.load()
    cp.update(profile.load(graph_profile).overrides.get("exo_control", {}))
    if kp is not None:
        cp["kp_Nm_per_rad"] = list(kp)
    if kd is not None:
        cp["kd_Nms_per_rad"] = list(kd)
    return cp


def walk(rate_hz: float, cp: dict, strides: int, speed: float = 0.8, graph_profile: str = "guest",
         stalls: float = 0.0, seed: int = 0) -> dict:
    """The closed loop at ``rate_hz`` for ``strides`` strides after the ramp-in -> figures.
    ``stalls``: the fraction of SYNC periods that last 2-3 periods instead of one (a busy host's
    late SYNCs, drawn from ``seed``)."""
    mp = model_params.load()
    nodep = {**mp["model_node"], **{k.split(".", 1)[1]: v for k, v in profile.load(graph_profile).parameters("model_node").items()}}
    mp["model_node"] = {**nodep, "load": "suspended"}
    reference = WalkReference(mp, speed=speed)
    stream = ReferenceStream(reference, nodep["horizon_s"], nodep["point_period_s"], nodep["step_s"])
    ctrl = Controller(contract.JOINTS, mp, cp)
    motors = list(ctrl.motors)
    legs = {side: LegPlant(ModuleDrive(), ModuleDrive(), mp, seed=i) for i, side in enumerate(("left", "right"))}
    seat = [(legs[m.split("_")[0]], 0 if "_hip" in m else 1) for m in motors]   # module -> (its leg, 0 hip / 1 knee)
    drives = [(plant, motors.index(f"{side}_hip_motor"), motors.index(f"{side}_knee_motor")) for side, plant in legs.items()]
    knees = [i for i, j in enumerate(ctrl.joints) if j.endswith("knee")]
    publish_every = max(1, round(rate_hz / nodep["publish_rate_hz"]))
    judged_from = float(nodep["ramp_time_s"]) + 1.0   # s: after the ramp-in to walking
    n = int((judged_from + strides * 120.0 / cadence_at(speed)) * rate_hz)
    rng = np.random.default_rng(seed)
    periods = np.where(rng.random(n) < stalls, rng.uniform(2.0, 3.0, n), 1.0) / rate_hz
    command = np.zeros(len(motors))   # computed at the last SYNC: latched by the modules at this one
    err, knee_speed, faulted, t = [], 0.0, "", T0
    for k in range(n):
        if k % publish_every == 0:
            c = stream.chunk(t)
            ctrl.reference = Chunk(c.joints, c.start, c.t, c.position, c.velocity, c.acceleration, c.effort)
            ctrl.walking = c.current.walking
        pos = np.array([plant.module_angles()[i] for plant, i in seat])
        vel = np.array([plant.module_speeds()[i] for plant, i in seat])
        tau = np.array([plant.torque[i] for plant, i in seat])
        applied = command
        out = ctrl.update(t, t, pos, vel, tau, t, "")
        command = out.torque.copy()
        if k == 1:
            ok, msg = ctrl.enable(True)
            assert ok, msg
            reference.start()
        if ctrl.state == "FAULT" and not faulted:
            faulted = f"{t - T0:.2f} s: {ctrl.sm.reason}"
        if t - T0 > judged_from and ctrl.state in ("STANDING", "WALKING"):
            err.append(out.q - ctrl.reference.sample(t, np.empty((4, len(ctrl.joints))))[0])
            knee_speed = max(knee_speed, float(np.max(np.abs(out.qd[knees]))))
        for plant, hip, knee in drives:
            plant.step(periods[k], float(applied[hip]), float(applied[knee]))
        t += periods[k]
    e = np.rad2deg(np.array(err)) if err else np.full((1, 4), np.nan)
    return {"rms_deg": dict(zip(ctrl.joints, np.sqrt(np.mean(e ** 2, axis=0)).round(2).tolist())),
            "knee_speed_max": knee_speed, "fault": faulted, "cycles": n}
