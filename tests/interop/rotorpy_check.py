#!/usr/bin/env python3
"""Cross-check of the rigid-body quadrotor (sim_plant::quadrotor) against rotorpy's
Multirotor (PyPI rotorpy, an independent simulator), with the same airframe:

- open loop: the same rotor speed command sequence (hover, a roll doublet, a pitch pulse, a
  yaw pulse, a climb) flown by both bodies for 5 s;
- closed loop: the same setpoint sequence (a hold at 1.5 m, a position step with a climb and
  a yaw change, a velocity command; inside the paper rules' 3 m ceiling) for 5 s, our on-board controller flying rotorpy's body through
  `shepherd vehicle serve`, against `shepherd vehicle fly` flying ours.

Prints one JSON object: per check, the largest position, velocity and attitude differences
over the flight and how far the vehicle went (the test that calls it holds them to its
tolerances: tests/cli.rs).

The airframe is `shepherd vehicle airframe` (PX4's X500) with one change: rotorpy's motor
model has one time constant, so both take the speeding-up one for slowing down too. Rotor
layout and turning directions are the airframe's (quad X, PX4's motor order: rotors 1 and 2
turn counter-clockwise seen from above). rotorpy's gravity is set to ours (9.80665 m/s^2),
its aerodynamics on (parasitic drag and rotor drag; translational lift, induced inflow and
flapping at 0, as our model has none), no ground, its integrator RK45 with tight tolerances.
  tests/interop/rotorpy_check.py SHEPHERD_BINARY
"""
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np
import yaml
from rotorpy.vehicles.multirotor import Multirotor

G = 9.80665
H = 0.002
STEPS = 2500  # 5 s


def airframe(shepherd):
    text = subprocess.run([shepherd, "vehicle", "airframe"], check=True, capture_output=True, text=True).stdout
    af = yaml.safe_load(text)
    af["motor_tau_down_s"] = af["motor_tau_up_s"]
    return af


def rotorpy_params(af):
    a = af["arm_xy"]
    k = af["thrust_coefficient"]
    return {
        "mass": af["mass"],
        "Ixx": af["inertia"][0], "Iyy": af["inertia"][1], "Izz": af["inertia"][2],
        "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "num_rotors": 4,
        "rotor_pos": {
            "r1": a * np.array([1.0, -1.0, 0.0]),
            "r2": a * np.array([-1.0, 1.0, 0.0]),
            "r3": a * np.array([1.0, 1.0, 0.0]),
            "r4": a * np.array([-1.0, -1.0, 0.0]),
        },
        # Yaw moment sign per rotor: a counter-clockwise rotor pushes the body clockwise.
        "rotor_directions": np.array([-1, -1, 1, 1]),
        "rI": np.zeros(3),
        "c_Dx": af["body_drag"][0], "c_Dy": af["body_drag"][1], "c_Dz": af["body_drag"][2],
        "k_eta": k,
        "k_m": af["moment_constant"] * k,
        "k_d": af["rotor_drag"],
        "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
        "tau_m": af["motor_tau_up_s"],
        "rotor_speed_min": af["rotor_speed_min"],
        "rotor_speed_max": af["rotor_speed_max"],
        "motor_noise_std": 0.0,
    }


def vehicle(af, initial):
    v = Multirotor(rotorpy_params(af), initial_state=initial, control_abstraction="cmd_motor_speeds", aero=True, enable_ground=False,
                   integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-10})
    v.g = G
    v.weight = np.array([0.0, 0.0, -v.mass * G])
    return v


def initial_state(af, z):
    w = math.sqrt(af["mass"] * G / (4 * af["thrust_coefficient"]))
    return {"x": np.array([0.0, 0.0, z]), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
            "wind": np.zeros(3), "rotor_speeds": np.full(4, w)}, w


def ours(s):
    return {"pos": list(map(float, s["x"])), "vel": list(map(float, s["v"])), "att_xyzw": list(map(float, s["q"])),
            "rates": list(map(float, s["w"])), "rotors": list(map(float, s["rotor_speeds"]))}


def att_angle(q1, q2):
    d = abs(float(np.dot(np.asarray(q1), np.asarray(q2))))
    return math.degrees(2 * math.acos(min(1.0, d)))


def compare(theirs, mine):
    pos = max(float(np.linalg.norm(np.asarray(a["x"]) - np.asarray(b["pos"]))) for a, b in zip(theirs, mine))
    vel = max(float(np.linalg.norm(np.asarray(a["v"]) - np.asarray(b["vel"]))) for a, b in zip(theirs, mine))
    att = max(att_angle(a["q"], b["att_xyzw"]) for a, b in zip(theirs, mine))
    travel = float(np.linalg.norm(np.asarray(mine[-1]["pos"]) - np.asarray(mine[0]["pos"])))
    tilt = max(math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (s["att_xyzw"][0] ** 2 + s["att_xyzw"][1] ** 2))))) for s in mine)
    return {"steps": len(mine) - 1, "seconds": (len(mine) - 1) * H, "max_position_m": pos, "max_velocity_m_s": vel,
            "max_attitude_deg": att, "displacement_m": travel, "max_tilt_deg": tilt}


def fly_ours(shepherd, af_file, flight):
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(flight, f)
    try:
        out = subprocess.run([shepherd, "vehicle", "fly", f.name, "--airframe", af_file], check=True, capture_output=True, text=True).stdout
    finally:
        os.unlink(f.name)
    return json.loads(out)["states"]


def copy(s):
    return {k: np.array(v, dtype=float) for k, v in s.items()}


def open_loop(shepherd, af, af_file):
    s0, w = initial_state(af, 5.0)
    cmds = []
    for k in range(STEPS):
        t = k * H
        c = [w, w, w, w]
        if 0.5 <= t < 0.7:    # roll: the +y rotors (2, 3) up, the -y ones (1, 4) down
            c = [w * 0.99, w * 1.01, w * 1.01, w * 0.99]
        elif 0.7 <= t < 0.9:  # and back
            c = [w * 1.01, w * 0.99, w * 0.99, w * 1.01]
        elif 1.0 <= t < 1.2:  # pitch: the front rotors (1, 3) down, the rear (2, 4) up
            c = [w * 0.995, w * 1.005, w * 0.995, w * 1.005]
        elif 1.5 <= t < 2.0:  # yaw: the counter-clockwise pair (1, 2) up, the clockwise down
            c = [w * 1.03, w * 1.03, w * 0.97, w * 0.97]
        elif 2.5 <= t < 3.5:  # climb
            c = [w * 1.04] * 4
        cmds.append(c)
    v = vehicle(af, s0)
    theirs = [copy(s0)]
    s = copy(s0)
    for c in cmds:
        s = v.step(s, {"cmd_motor_speeds": np.array(c)}, H)
        theirs.append(copy(s))
    mine = fly_ours(shepherd, af_file, {"h": H, "initial": ours(s0), "rotors": cmds})
    return compare(theirs, mine)


def setpoints():
    sps = []
    for k in range(STEPS):
        t = k * H
        if t < 0.5:
            sp = {"position": [0.0, 0.0, 1.5], "velocity": [None, None, None], "yaw": 0.0}
        elif t < 2.5:
            sp = {"position": [3.0, 1.0, 2.5], "velocity": [None, None, None], "yaw": 0.5}
        else:
            sp = {"position": [None, None, 2.5], "velocity": [1.5, -1.0, None], "yaw": 0.5}
        sps.append(sp)
    return sps


def closed_loop(shepherd, af, af_file):
    s0, _ = initial_state(af, 1.5)
    sps = setpoints()
    v = vehicle(af, s0)
    ctrl = subprocess.Popen([shepherd, "vehicle", "serve", "--airframe", af_file], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
    theirs = [copy(s0)]
    s = copy(s0)
    try:
        for sp in sps:
            ctrl.stdin.write(json.dumps({"h": H, "state": ours(s), "setpoint": sp}) + "\n")
            ctrl.stdin.flush()
            reply = json.loads(ctrl.stdout.readline())
            if reply.get("rotors") is None:
                raise SystemExit(f"the controller refused a step: {reply}")
            s = v.step(s, {"cmd_motor_speeds": np.array(reply["rotors"])}, H)
            theirs.append(copy(s))
    finally:
        ctrl.stdin.close()
        ctrl.wait(timeout=10)
    mine = fly_ours(shepherd, af_file, {"h": H, "initial": ours(s0), "setpoints": sps})
    return compare(theirs, mine)


def main():
    shepherd = sys.argv[1]
    af = airframe(shepherd)
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        yaml.safe_dump(af, f)
    try:
        report = {"open_loop": open_loop(shepherd, af, f.name), "closed_loop": closed_loop(shepherd, af, f.name)}
    finally:
        os.unlink(f.name)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
