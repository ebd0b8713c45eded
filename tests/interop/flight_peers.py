"""Independent peers playing the flight stack's side against a free-running bridge, and the
node set's side (planner setpoints, arena states) around it:

  flight_peers.py px4       Cyclone DDS with px4_msgs types built from msgs/upstream/px4_msgs
                            by rosbags' parser, against px4_bridge
  flight_peers.py mavlink   pymavlink as the autopilot (UDP), Cyclone DDS for the ROS side,
                            against mavlink_bridge

Each plays a vehicle that does what it is told (arming, take-off, mode switches, landing),
checks what the bridge sends by numbers worked out by hand, then stops the planner's
setpoints: the bridge's supervisor must hold, land and disarm the vehicle. It also measures
the setpoint-to-wire latency (planner setpoint written -> the bridge's setpoint read) and
the spacing of the bridge's stream. Prints one JSON report; exits 1 if a check failed."""

import argparse
import random
import json
import math
import os
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import msgtypes
from peer import Report, wait_matched

RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100), Policy.Durability.Volatile)
LATCHED = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1), Policy.Durability.TransientLocal)
# What PX4's uXRCE-DDS client reads /fmu/in with, and publishes /fmu/out with.
PX4_IN = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(50), Policy.Durability.Volatile)
PX4_OUT = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1), Policy.Durability.TransientLocal)
SENSOR = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(50), Policy.Durability.Volatile)

CRUISE = 1.6


def zero(ct, ros_name, **fields):
    """An instance of a ROS type with every field zero / empty, then `fields`."""
    cls = ct.get(ros_name)
    _consts, defs = ct.defs[ros_name]
    from rosbags.interfaces import Nodetype
    values = {}
    for name, (kind, detail) in defs:
        if name in fields:
            continue
        if kind == Nodetype.BASE:
            values[name] = {"string": "", "bool": False, "float32": 0.0, "float64": 0.0}.get(detail[0], 0)
        elif kind == Nodetype.NAME:
            values[name] = zero(ct, detail)
        elif kind == Nodetype.ARRAY:
            inner, n = detail
            values[name] = [zero_base(ct, inner) for _ in range(n)]
        else:
            values[name] = []
    values.update(fields)
    return cls(**values)


def zero_base(ct, node):
    from rosbags.interfaces import Nodetype
    kind, detail = node
    if kind == Nodetype.BASE:
        return {"bool": False, "float32": 0.0, "float64": 0.0}.get(detail[0], 0)
    return zero(ct, detail)


def stamp(ct, t, frame="map"):
    sec = int(math.floor(t))
    return zero(ct, "std_msgs/msg/Header", stamp=zero(ct, "builtin_interfaces/msg/Time", sec=sec, nanosec=int(round((t - sec) * 1e9))), frame_id=frame)


def quantiles(xs):
    if not xs:
        return None
    xs = sorted(xs)
    q = lambda f: xs[min(len(xs) - 1, int(round((len(xs) - 1) * f)))]
    return {"n": len(xs), "p50": q(0.5), "p99": q(0.99), "max": xs[-1]}


# The namespace the bridge runs in (its `__ns`, e.g. "px4_1"): its relative topic names
# are under it, as a namespaced PX4's /fmu topics are (uXRCE-DDS agent with -n).
NS = ""


def rt(name):
    """The DDS topic of ROS topic `name` (relative, so in the namespace)."""
    return f"rt/{NS}/{name}" if NS else f"rt/{name}"


class RosSide:
    """The node set's side of the bridge: planner setpoints and arena states in, odometry
    and the supervisor's status out."""

    def __init__(self, dp, ct):
        self.ct = ct
        self.sp_w = DataWriter(dp, Topic(dp, rt("planner/setpoint"), ct.get("shepherd_msgs/msg/TrajectorySetpoint")), qos=RELIABLE)
        self.state_w = DataWriter(dp, Topic(dp, rt("arena/state"), ct.get("shepherd_msgs/msg/ArenaState")), qos=RELIABLE)
        self.odom_r = DataReader(dp, Topic(dp, rt("drone/odom"), ct.get("nav_msgs/msg/Odometry")), qos=SENSOR)
        self.status_r = DataReader(dp, Topic(dp, rt("supervisor/status"), ct.get("shepherd_msgs/msg/SupervisorStatus")), qos=LATCHED)
        self.statuses = []

    def endpoints(self):
        return [self.sp_w, self.state_w, self.odom_r, self.status_r]

    def setpoint(self, t, x, y, z, vel=None):
        nan = float("nan")
        v = vel if vel is not None else [nan, nan, nan]
        pos = [x, y, z] if vel is None else [nan, nan, z]
        self.sp_w.write(self.ct.get("shepherd_msgs/msg/TrajectorySetpoint")(header=stamp(self.ct, t), position=pos, velocity=v, yaw=nan))

    def state(self, t):
        self.state_w.write(zero(self.ct, "shepherd_msgs/msg/ArenaState", header=stamp(self.ct, t)))

    def poll_status(self):
        for s in self.status_r.take(N=100):
            self.statuses.append((s.state, s.reason))
        return self.statuses[-1] if self.statuses else None


class Vehicle:
    """A vehicle that does what it is told: arms, climbs, switches mode, lands."""

    def __init__(self):
        self.armed = False
        self.mode = "idle"
        self.z = 0.0
        self.takeoff_alt = CRUISE

    def step(self, dt):
        if self.mode == "takeoff":
            self.z = min(self.takeoff_alt, self.z + 1.0 * dt)
            if self.z >= self.takeoff_alt:
                self.mode = "hold"
        elif self.mode == "land":
            self.z = max(0.0, self.z - 0.7 * dt)

    @property
    def landed(self):
        return self.z <= 0.01


def px4(args):
    ct = msgtypes.CycloneTypes(msgtypes.typestore()[1])
    dp = DomainParticipant(0)
    ros = RosSide(dp, ct)
    ocm_r = DataReader(dp, Topic(dp, rt("fmu/in/offboard_control_mode"), ct.get("px4_msgs/msg/OffboardControlMode")), qos=PX4_IN)
    sp_r = DataReader(dp, Topic(dp, rt("fmu/in/trajectory_setpoint"), ct.get("px4_msgs/msg/TrajectorySetpoint")), qos=PX4_IN)
    cmd_r = DataReader(dp, Topic(dp, rt("fmu/in/vehicle_command"), ct.get("px4_msgs/msg/VehicleCommand")), qos=PX4_IN)
    odom_w = DataWriter(dp, Topic(dp, rt("fmu/out/vehicle_odometry"), ct.get("px4_msgs/msg/VehicleOdometry")), qos=PX4_OUT)
    # Each release's names and layouts (PX4/px4_msgs release branches, vendored under
    # msgs/upstream/: a message at MESSAGE_VERSION N > 0 is published as <topic>_vN).
    status_topic, status_type, battery_topic, battery_type, ack_topic, ack_type = {
        "1.15": ("vehicle_status", "px4_msgs/msg/VehicleStatus", None, None, "vehicle_command_ack", "px4_msgs/msg/VehicleCommandAck"),
        "1.16": ("vehicle_status_v1", "px4_msgs/msg/VehicleStatus", "battery_status", "px4_msgs/msg/BatteryStatus", "vehicle_command_ack", "px4_msgs/msg/VehicleCommandAck"),
        "1.17": ("vehicle_status_v1", "px4_msgs/msg/VehicleStatus", "battery_status_v1", "px4_msgs_1_18/msg/BatteryStatus", "vehicle_command_ack", "px4_msgs/msg/VehicleCommandAck"),
        "1.18": ("vehicle_status_v4", "px4_msgs_1_18/msg/VehicleStatus", "battery_status_v1", "px4_msgs_1_18/msg/BatteryStatus", "vehicle_command_ack_v1", "px4_msgs_1_18/msg/VehicleCommandAck"),
    }[args.release]
    status_w = DataWriter(dp, Topic(dp, rt(f"fmu/out/{status_topic}"), ct.get(status_type)), qos=PX4_OUT)
    battery_w = DataWriter(dp, Topic(dp, rt(f"fmu/out/{battery_topic}"), ct.get(battery_type)), qos=PX4_OUT) if battery_topic else None
    ack_w = DataWriter(dp, Topic(dp, rt(f"fmu/out/{ack_topic}"), ct.get(ack_type)), qos=PX4_OUT)
    timesync_w = DataWriter(dp, Topic(dp, rt("fmu/out/timesync_status"), ct.get("px4_msgs/msg/TimesyncStatus")), qos=PX4_OUT)
    # PX4 booted --boot-s before the peer started (drawn when not given). With
    # UXRCE_DDS_SYNCT (--synct 1, PX4's default) its client sends stamps on the agent's clock
    # (ours: wall time) and timesync_status (PX4 - agent); without, its boot clock.
    boot = time.time() - (args.boot_s if args.boot_s is not None else random.Random(args.system_id + 100).uniform(5.0, 65.0))

    def px4_us(wall):
        return int((wall if args.synct else wall - boot) * 1e6)
    in_stamps = []  # the timestamps of what the bridge sent (px4-ros2-interface-lib: 0)
    land_w = DataWriter(dp, Topic(dp, rt("fmu/out/vehicle_land_detected"), ct.get("px4_msgs/msg/VehicleLandDetected")), qos=PX4_OUT)
    r = Report()
    r.check(wait_matched(ocm_r, sp_r, cmd_r, odom_w, status_w, *ros.endpoints()), "the bridge's endpoints never matched ours")
    veh = Vehicle()
    nav = {"idle": 2, "hold": 4, "takeoff": 17, "land": 18, "offboard": 14}
    ocm_times, commands, sps = [], [], []
    targets_seen = set()
    sent = {}  # planner setpoint id -> time written
    latencies = []
    t0 = time.time()
    k = 0
    phase = "flying"
    game_since = None
    stop_at = None
    odometry_checked = False
    odom_sample = None
    battery_next = 0.0
    while time.time() - t0 < args.seconds:
        now = time.time()
        t = now - t0
        dt = 0.02
        for m in ocm_r.take(N=100):
            # When the bridge wrote it (its DDS source timestamp): the stream's own spacing.
            ocm_times.append(m.sample_info.source_timestamp * 1e-9)
            in_stamps.append(m.timestamp)
        for c in cmd_r.take(N=100):
            in_stamps.append(c.timestamp)
            targets_seen.add((c.target_system, c.target_component))
            # PX4 ignores a command unless it is for its MAV_SYS_ID or for all (target 0).
            if c.target_system not in (0, args.system_id):
                continue
            commands.append([c.command, c.param1, c.param2, c.param3])
            # PX4 answers every command it takes for itself (here: accepted).
            ack_w.write(zero(ct, ack_type, timestamp=int((now - t0) * 1e6), command=c.command, result=0, target_system=c.source_system, target_component=c.source_component))
            if c.command == 400:
                if c.param1 >= 0.5:
                    veh.armed = True
                elif veh.landed:
                    veh.armed = False
            elif c.command == 22 and veh.armed:
                r.check(math.isnan(c.param7), f"take-off param7 {c.param7}: must be NaN (PX4 then climbs MIS_TAKEOFF_ALT)")
                veh.mode = "takeoff"
            elif c.command == 176 and c.param2 == 6:
                # PX4 switches to offboard only with the stream above 2 Hz in the last second.
                recent = [x for x in ocm_times if now - x <= 1.0]
                if len(recent) > 2:
                    veh.mode = "offboard"
            elif c.command == 176 and c.param2 == 4 and c.param3 == 3:
                veh.mode = "hold"
            elif c.command == 21:
                veh.mode = "land"
        for s in sp_r.take(N=100):
            sps.append(s)
            in_stamps.append(s.timestamp)
            key = round(s.position[1], 3)  # NED y = map x (default pose): the setpoint's id
            if key in sent and veh.mode == "offboard" and abs(s.position[0] - 5.0) < 1e-4:
                # The bridge's write time (source timestamp) against ours: its processing
                # and the input's delivery, without this loop's polling.
                latencies.append((s.sample_info.source_timestamp - sent.pop(key)) * 1e-6)
        veh.step(dt)
        # PX4's side: odometry (NED) and status at 50 Hz; heading north, level.
        us = px4_us(time.time())
        if args.synct and int(t * 10) != int((t - dt) * 10):
            # timesync_status at 10 Hz (dds_topics.yaml rate_limit): PX4 - agent, us.
            offset = int((time.time() - boot) * 1e6) - int(time.time() * 1e6)
            timesync_w.write(zero(ct, "px4_msgs/msg/TimesyncStatus", timestamp=us, source_protocol=2, remote_timestamp=int(time.time() * 1e6), observed_offset=offset, estimated_offset=offset, round_trip_time=200))
        odom_w.write(zero(ct, "px4_msgs/msg/VehicleOdometry", timestamp=us, timestamp_sample=us, pose_frame=1, position=[8.0, 2.0, -veh.z], q=[1.0, 0.0, 0.0, 0.0], velocity_frame=1, velocity=[0.0, 0.0, 0.0], angular_velocity=[0.0, 0.0, 0.0]))
        status_w.write(zero(ct, status_type, timestamp=us, arming_state=2 if veh.armed else 1, nav_state=nav[veh.mode], nav_state_user_intention=nav[veh.mode], pre_flight_checks_pass=True, system_id=args.system_id, component_id=1))
        # PX4's land detector, as PX4 publishes it beside the status.
        land_w.write(zero(ct, "px4_msgs/msg/VehicleLandDetected", timestamp=us, landed=veh.landed, maybe_landed=veh.landed, ground_contact=veh.landed))
        st = ros.poll_status()
        if st and st[0] == "game" and game_since is None:
            game_since = t
        if battery_w is not None and t >= battery_next:
            battery_next = t + 0.5
            # Battery at 2 Hz; with --battery-low-after S it falls to 10 % S s into the game.
            low = args.battery_low_after is not None and game_since is not None and t - game_since > args.battery_low_after
            battery_w.write(zero(ct, battery_type, timestamp=us, connected=True, voltage_v=15.2, current_a=-1.0, current_average_a=-1.0, discharged_mah=-1.0, remaining=0.1 if low else 0.9, scale=-1.0, time_remaining_s=float("nan"), temperature=float("nan"), id=1))
        # The estimator stays up; only the planner stops (a setpoint failsafe, not an estimate one).
        ros.state(t)
        if phase == "flying":
            k += 1
            x = 0.001 * (k % 5000)
            # A hold setpoint 5 m north of the arena origin (map y = north), at cruise height.
            sent[round(x, 3)] = time.time_ns()
            ros.setpoint(t, x, 5.0, CRUISE)
            if game_since is not None and t - game_since > 2.0:
                phase = "stopped"
                stop_at = t
        # The odometry check, once: heading east, moving north at 1 m/s, 1.5 m up, at NED (3, 4).
        if game_since is not None and not odometry_checked:
            check_wall = time.time()
            us = px4_us(check_wall)
            odom_w.write(zero(ct, "px4_msgs/msg/VehicleOdometry", timestamp=us + 1, timestamp_sample=us + 1, pose_frame=1, position=[3.0, 4.0, -1.5], q=[math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)], velocity_frame=1, velocity=[1.0, 0.0, 0.0], angular_velocity=[0.0, 0.0, 0.0]))
            end = time.time() + 2.0
            while time.time() < end and odom_sample is None:
                for o in ros.odom_r.take(N=200):
                    if abs(o.pose.pose.position.x - 4.0) < 1e-5:
                        odom_sample = o
                time.sleep(0.005)
            odometry_checked = True
        if phase == "stopped" and st and st[0] == "done":
            break
        time.sleep(max(0.0, dt - (time.time() - now)))
    # What the bridge streamed.
    gaps = [b - a for a, b in zip(ocm_times, ocm_times[1:])]
    window = [x for x in ocm_times if ocm_times and ocm_times[-1] - 2.0 <= x]
    rate = (len(window) - 1) / (window[-1] - window[0]) if len(window) > 2 else 0.0
    r.check(rate >= 10.0, f"offboard_control_mode at {rate:.1f} Hz over the last 2 s: PX4 needs >= 10 Hz from this bridge")
    r.check(len(ocm_times) > 0 and ocm_times[0] - t0 < 3.0, "the offboard stream did not start before the mode switch")
    in_game = [s for s in sps if abs(s.position[0] - 5.0) < 1e-4]
    r.check(len(in_game) > 10, f"no trajectory setpoint 5 m north (NED x = +5) of the arena origin: saw {len(sps)} setpoints, last {sps[-1].position if sps else None}")
    if in_game:
        s = in_game[-1]
        r.check(abs(s.position[2] + CRUISE) < 1e-5, f"NED z {s.position[2]}: 1.6 m up is d = -1.6")
        r.check(all(math.isnan(v) for v in list(s.velocity) + list(s.acceleration) + list(s.jerk)) and math.isnan(s.yaw), f"unused fields must be NaN: {s}")
    names = [c[0] for c in commands]
    r.check(targets_seen == {(args.system_id, 1)}, f"every command addressed to PX4's system {args.system_id}, component 1 (its vehicle_status): saw {sorted(targets_seen)}")
    r.check(400 in names and 22 in names and [176, 6.0] in [[c[0], c[2]] for c in commands], f"commands seen: {sorted(set(names))}")
    r.check(odom_sample is not None, "the odometry sample never came out on /drone/odom")
    if odom_sample is not None:
        p, q, v = odom_sample.pose.pose.position, odom_sample.pose.pose.orientation, odom_sample.twist.twist.linear
        r.check(abs(p.x - 4.0) < 1e-5 and abs(p.y - 3.0) < 1e-5 and abs(p.z - 1.5) < 1e-5, f"NED (3, 4, -1.5) is ENU (4, 3, 1.5): got {p}")
        r.check(abs(abs(q.w) - 1.0) < 1e-5, f"heading east is ENU yaw 0 (identity quaternion): got {q}")
        r.check(abs(v.x) < 1e-5 and abs(v.y - 1.0) < 1e-5 and abs(v.z) < 1e-5, f"moving north while facing east is body-left 1 m/s: got {v}")
        r.check(odom_sample.header.frame_id == "odom" and odom_sample.child_frame_id == "base_link", "REP 105 frames")
        # PX4's stamp on the bridge's clock (wall time here), on either PX4 clock.
        stamp = odom_sample.header.stamp.sec + odom_sample.header.stamp.nanosec * 1e-9
        r.check(abs(stamp - check_wall) < 0.02, f"/drone/odom stamped {stamp:.4f}, sent at {check_wall:.4f} on our clock (PX4 booted {time.time() - boot:.1f} s ago, UXRCE_DDS_SYNCT {args.synct})")
    r.check(in_stamps and all(x == 0 for x in in_stamps), f"free-running, what the bridge sends PX4 is stamped 0 (PX4 stamps on arrival, as px4-ros2-interface-lib sends): saw {sorted(set(in_stamps))[:5]}")
    reasons = [s for s in ros.statuses if s[0] in ("hold", "landing", "done")]
    why = "battery_low" if args.battery_low_after is not None else "setpoint_stale"
    r.check(("hold", why) in ros.statuses, f"the supervisor must hold ({why}); saw {ros.statuses}")
    r.check(any(s[0] == "done" for s in reasons), f"the supervisor must land and disarm after the hold; saw {ros.statuses}")
    r.check(not veh.armed, "the vehicle was left armed")
    r.check([c for c in commands if c[0] == 176 and c[2] == 4 and c[3] == 3] != [], "no Hold (AUTO_LOITER) command after the setpoints stopped")
    r.data.update(states=ros.statuses, ocm_rate_hz=rate, commands=sorted(set(names)), latency_ms=quantiles(latencies), stream_gap_ms=quantiles([g * 1e3 for g in gaps]))
    return r


def mavlink(args):
    os.environ["MAVLINK20"] = "1"  # MAVLink 2 (ODOMETRY, id 331, has no MAVLink 1 form)
    from pymavlink import mavutil
    ct = msgtypes.CycloneTypes(msgtypes.typestore()[1])
    dp = DomainParticipant(0)
    ros = RosSide(dp, ct)
    r = Report()
    r.check(wait_matched(*ros.endpoints()), "the bridge's DDS endpoints never matched ours")
    mav = mavutil.mavlink_connection(f"udpout:127.0.0.1:{args.port}", source_system=args.system_id, source_component=1, dialect="common")
    m = mav.mav
    GUIDED, LOITER, LAND, STABILIZE, BRAKE = 4, 5, 9, 0, 17
    veh = Vehicle()
    mode = STABILIZE
    # ArduCopter streams nothing but HEARTBEAT until asked: its SRn_* group rates default to
    # 0 (GCS_MAVLink_Parameters.cpp). SET_MESSAGE_INTERVAL sets one message (DENIED for one
    # it cannot send, param3 != 0 or an interval below -1; -1 stops, 0 back to the group's
    # rate); REQUEST_DATA_STREAM sets a group (POSITION 6: LOCAL_POSITION_NED; EXTRA1 10:
    # ATTITUDE; EXTENDED_STATUS 2: SYS_STATUS; ALL 0: every group). ATTITUDE_QUATERNION (31)
    # and EXTENDED_SYS_STATE (245) are in no group. With --legacy-streams it is an autopilot
    # without SET_MESSAGE_INTERVAL (UNSUPPORTED), served by groups alone.
    GROUPS = {2: [1], 6: [32], 10: [30], 0: [1, 30, 32]}
    SENDABLE = {1, 30, 31, 32, 245}
    override, group_rate, next_due = {}, {}, {}
    asked = []  # (message id, interval us) as the bridge asked

    def interval(mid):
        if mid in override:
            return override[mid]
        return group_rate.get(mid)

    beats, targets, commands = [], [], []
    cmd_targets = set()
    sent, latencies = {}, []
    t0 = time.time()
    # The autopilot booted --boot-s before the peer started (drawn when not given): its
    # time_boot_ms and TIMESYNC clock are since then, not ours.
    boot = t0 - (args.boot_s if args.boot_s is not None else random.Random(args.system_id).uniform(5.0, 65.0))
    ts_answers, our_ts = [], {}  # the bridge's answers to our TIMESYNC requests; ours by ts1
    ts_asked = 0  # the bridge's requests we answered
    target_lag = []  # our boot clock minus a target's time_boot_ms, at its arrival, s
    last_ts = -100.0
    last_beat = -1.0
    k = 0
    phase = "flying"
    game_since = None
    odom_sample = None
    odometry_msg = None
    odometry_checked = False
    while time.time() - t0 < args.seconds:
        now = time.time()
        t = now - t0
        dt = 0.02
        while True:
            left = now + dt - time.time()
            msg = mav.recv_match(blocking=True, timeout=left) if left > 0.0005 else mav.recv_match(blocking=False)
            if msg is None:
                if time.time() >= now + dt:
                    break
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                beats.append((time.time(), msg.type, msg.autopilot))
            elif kind == "TIMESYNC":
                if msg.tc1 == 0:
                    # ArduPilot answers with its boot clock in ns (GCS_Common.cpp, handle_timesync).
                    ts_asked += 1
                    m.timesync_send(int((time.time() - boot) * 1e9), msg.ts1)
                elif msg.ts1 in our_ts:
                    ts_answers.append((msg.tc1, time.time_ns()))
            elif kind == "SET_POSITION_TARGET_LOCAL_NED":
                targets.append(msg)
                target_lag.append((time.time() - boot) - msg.time_boot_ms * 1e-3)
                key = round(msg.y, 3)
                if key in sent and mode == GUIDED and not veh.landed:
                    latencies.append((time.time() - sent.pop(key)) * 1e3)
            elif kind == "REQUEST_DATA_STREAM":
                asked.append(("group", msg.req_stream_id, msg.req_message_rate))
                if msg.start_stop in (0, 1):
                    for mid in GROUPS.get(msg.req_stream_id, []):
                        if msg.start_stop == 0 or msg.req_message_rate == 0:
                            group_rate.pop(mid, None)
                        else:
                            group_rate[mid] = 1.0 / msg.req_message_rate
                        next_due[mid] = time.time()
            elif kind == "COMMAND_LONG":
                cmd_targets.add((msg.target_system, msg.target_component))
                # ArduPilot handles what is for its system or for all (MAVLink_routing.cpp).
                if msg.target_system not in (0, args.system_id):
                    continue
                commands.append([msg.command, msg.param1, msg.param2, msg.param7])
                result = 0
                if msg.command == 511:
                    mid, us = int(msg.param1), msg.param2
                    asked.append((mid, us))
                    if args.legacy_streams:
                        result = 3  # MAV_RESULT_UNSUPPORTED
                    elif msg.param3 != 0 or us < -1 or mid not in SENDABLE:
                        result = 2  # MAV_RESULT_DENIED
                    else:
                        if us == 0:
                            override.pop(mid, None)
                        else:
                            override[mid] = None if us < 0 else max(us, 1000.0) * 1e-6
                        next_due[mid] = time.time()
                elif msg.command == 400:
                    if msg.param1 >= 0.5:
                        veh.armed = True
                    elif veh.landed:
                        veh.armed = False
                    else:
                        result = 4
                elif msg.command == 176:
                    mode = int(msg.param2)
                    if mode == LAND:
                        veh.mode = "land"
                    elif mode in (LOITER, BRAKE):
                        veh.mode = "hold"
                elif msg.command == 22:
                    if mode == GUIDED and veh.armed:
                        veh.takeoff_alt = msg.param7
                        veh.mode = "takeoff"
                    else:
                        result = 4
                m.command_ack_send(msg.command, result)
        veh.step(dt)
        if mode == LAND and veh.landed and veh.armed:
            veh.armed = False  # ArduPilot LAND disarms on touchdown
        ms = int((now - boot) * 1e3)
        wall = time.time()
        if t - last_ts >= 10.0:
            # ArduPilot asks the other side's time every 10 s, unasked.
            last_ts = t
            ts1 = int((time.time() - boot) * 1e9)
            our_ts[ts1] = True
            m.timesync_send(0, ts1)
        for mid in sorted(SENDABLE):
            iv = interval(mid)
            if iv is None or wall < next_due.get(mid, wall):
                continue
            next_due[mid] = max(next_due.get(mid, wall) + iv, wall)
            if mid == 1:
                m.sys_status_send(0, 0, 0, 0, 12000, -1, 80, 0, 0, 0, 0, 0, 0)
            elif mid == 30:
                m.attitude_send(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            elif mid == 31:
                m.attitude_quaternion_send(ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            elif mid == 32:
                m.local_position_ned_send(ms, 8.0, 2.0, -veh.z, 0.0, 0.0, 0.0)
            elif mid == 245:
                m.extended_sys_state_send(0, 1 if veh.landed else 2)
        if t - last_beat >= 1.0:
            last_beat = t
            base = 1 | 16 | (128 if veh.armed else 0)
            m.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR, mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4 if veh.armed else 3)
        st = ros.poll_status()
        if st and st[0] == "game" and game_since is None:
            game_since = t
        ros.state(t)
        if phase == "flying":
            k += 1
            x = 0.001 * (k % 5000)
            if game_since is not None and t - game_since > 1.0:
                # Tracking: xy velocity 0.5 m/s east (map x), altitude held at 1.6 m.
                ros.setpoint(t, 0.0, 0.0, CRUISE, vel=[0.5, 0.0, float("nan")])
            else:
                ros.setpoint(t, x, 5.0, CRUISE)
                sent[round(x, 3)] = time.time()
            if game_since is not None and t - game_since > 3.0:
                phase = "stopped"
        if game_since is not None and not odometry_checked:
            sent_ms = ms
            # Heading east, moving north at 1 m/s, at NED (3, 4, -1.5); the attitude as the
            # streams asked for carry it (ATTITUDE: yaw +90 deg, roll and pitch 0).
            if args.legacy_streams:
                m.attitude_send(ms + 1, 0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0)
            else:
                m.attitude_quaternion_send(ms + 1, math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4), 0.0, 0.0, 0.0)
            m.local_position_ned_send(ms + 1, 3.0, 4.0, -1.5, 1.0, 0.0, 0.0)
            # ODOMETRY (local NED pose, FRD-body velocity): heading north, 1 m/s forward, at NED (6, 7, -2).
            m.odometry_send((ms + 2) * 1000, 1, 12, 6.0, 7.0, -2.0, [1.0, 0.0, 0.0, 0.0], 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, [float("nan")] + [0.0] * 20, [float("nan")] + [0.0] * 20)
            end = time.time() + 2.0
            while time.time() < end and (odom_sample is None or odometry_msg is None):
                for o in ros.odom_r.take(N=200):
                    if abs(o.pose.pose.position.x - 4.0) < 1e-5:
                        odom_sample = o
                    if abs(o.pose.pose.position.x - 7.0) < 1e-5:
                        odometry_msg = o
                time.sleep(0.005)
            odometry_checked = True
        if phase == "stopped" and st and st[0] == "done":
            break
    ours = [b for b in beats if b[2] == mavutil.mavlink.MAV_AUTOPILOT_INVALID]
    gaps = [b[0] - a[0] for a, b in zip(ours, ours[1:])]
    r.check(len(ours) >= 3 and all(b[1] == mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER for b in ours), f"the bridge's heartbeats: {len(ours)}")
    r.check(gaps and max(gaps) < 1.5, f"heartbeat gaps up to {max(gaps) if gaps else None} s (1 Hz expected)")
    hold = [x for x in targets if abs(x.x - 5.0) < 1e-4]
    r.check(len(hold) > 5, f"no position target 5 m north (x = +5 NED): {len(targets)} targets")
    if hold:
        h = hold[-1]
        r.check(h.type_mask == 3576 and h.coordinate_frame == 1, f"hold: position-only mask 3576 in MAV_FRAME_LOCAL_NED, got {h.type_mask} frame {h.coordinate_frame}")
        r.check(abs(h.z + CRUISE) < 1e-5, f"1.6 m up is z = -1.6: {h.z}")
    track = [x for x in targets if x.type_mask == 3527]
    r.check(len(track) > 5, f"tracking setpoints must go as whole-velocity targets (mask 3527): masks seen {sorted(set(x.type_mask for x in targets))}")
    if track:
        tr = track[-1]
        r.check(abs(tr.vy - 0.5) < 1e-5 and abs(tr.vx) < 1e-5, f"0.5 m/s east is vy = 0.5: got vx {tr.vx} vy {tr.vy}")
        r.check(abs(tr.vz - 1.5 * (-(CRUISE - veh.z))) < 0.05 or abs(tr.vz) < 1.0, f"vz closes the altitude error: {tr.vz}")
    names = [c[0] for c in commands]
    r.check(cmd_targets == {(args.system_id, 1)}, f"every command addressed to the autopilot's system {args.system_id}, component 1 (its heartbeat's): saw {sorted(cmd_targets)}")
    tgt = {(x.target_system, x.target_component) for x in targets}
    r.check(tgt == {(args.system_id, 1)}, f"every position target addressed to system {args.system_id}: saw {sorted(tgt)}")
    r.check([176, 4.0] in [[c[0], c[2]] for c in commands] and 400 in names and 22 in names, f"GUIDED, arm and take-off expected: {commands[:6]}")
    takeoff = [c for c in commands if c[0] == 22]
    r.check(bool(takeoff) and abs(takeoff[0][3] - CRUISE) < 1e-5, f"take-off param7 = cruise altitude: {takeoff[:1]}")
    r.check(odom_sample is not None, "LOCAL_POSITION_NED never came out on /drone/odom")
    if odom_sample is not None:
        p, q, v = odom_sample.pose.pose.position, odom_sample.pose.pose.orientation, odom_sample.twist.twist.linear
        r.check(abs(p.x - 4.0) < 1e-5 and abs(p.y - 3.0) < 1e-5 and abs(p.z - 1.5) < 1e-5, f"NED (3, 4, -1.5) is ENU (4, 3, 1.5): got {p}")
        r.check(abs(abs(q.w) - 1.0) < 1e-5, f"heading east is ENU yaw 0: got {q}")
        r.check(abs(v.x) < 1e-5 and abs(v.y - 1.0) < 1e-5, f"moving north facing east is body-left 1 m/s: got {v}")
        # Its time_boot_ms on the bridge's clock (wall time here): mapped through TIMESYNC.
        stamp = odom_sample.header.stamp.sec + odom_sample.header.stamp.nanosec * 1e-9
        want = boot + (sent_ms + 1) * 1e-3
        r.check(abs(stamp - want) < 0.005, f"/drone/odom stamped {stamp:.4f}: LOCAL_POSITION_NED's time_boot_ms {sent_ms + 1} is our {want:.4f} (the autopilot booted {t0 - boot:.3f} s before the peer)")
    r.check(len(ts_answers) >= 1 and all(abs(tc1 * 1e-9 - at * 1e-9) < 0.05 for tc1, at in ts_answers), f"the bridge answers TIMESYNC requests with its time in ns: {ts_answers}")
    r.check(ts_asked >= 1, "the bridge never asked the autopilot's time (TIMESYNC)")
    late = [x for x in target_lag[len(target_lag) // 2:]]
    r.check(bool(late) and all(-0.2 < x < 0.5 for x in late), f"position targets carry the autopilot's clock: lag {quantiles(late) if late else None} s")
    # What the bridge asked for: position and attitude every control step (50 Hz: 20,000 us),
    # by interval, or by group when the interval command is unsupported.
    if args.legacy_streams:
        groups = {a[1]: a[2] for a in asked if a[0] == "group"}
        r.check(groups.get(6) == 50 and groups.get(10) == 50, f"POSITION and EXTRA1 groups at 50 Hz expected, asked {asked[:12]}")
    else:
        ivs = {a[0]: a[1] for a in asked if a[0] != "group"}
        r.check(ivs.get(32) == 20000 and ivs.get(31) == 20000, f"LOCAL_POSITION_NED and ATTITUDE_QUATERNION every 20,000 us expected, asked {asked[:12]}")
        r.check(not any(a[0] == "group" for a in asked), f"no group requests when intervals are accepted: {asked[:12]}")
    r.check(odometry_msg is not None, "ODOMETRY never came out on /drone/odom")
    if odometry_msg is not None:
        p, q, v = odometry_msg.pose.pose.position, odometry_msg.pose.pose.orientation, odometry_msg.twist.twist.linear
        r.check(abs(p.x - 7.0) < 1e-5 and abs(p.y - 6.0) < 1e-5 and abs(p.z - 2.0) < 1e-5, f"ODOMETRY NED (6, 7, -2) is ENU (7, 6, 2): got {p}")
        r.check(abs(abs(q.w) - math.cos(math.pi / 4)) < 1e-5 and abs(abs(q.z) - math.sin(math.pi / 4)) < 1e-5, f"heading north is ENU yaw 90 deg: got {q}")
        r.check(abs(v.x - 1.0) < 1e-5 and abs(v.y) < 1e-5 and abs(v.z) < 1e-5, f"FRD forward 1 m/s is FLU forward 1 m/s: got {v}")
        stamp = odometry_msg.header.stamp.sec + odometry_msg.header.stamp.nanosec * 1e-9
        r.check(abs(stamp - (boot + (sent_ms + 2) * 1e-3)) < 0.005, f"ODOMETRY's time_usec since the autopilot's boot on our clock: {stamp:.4f}")
    r.check(("hold", "setpoint_stale") in ros.statuses, f"setpoints stopped: hold expected; saw {ros.statuses}")
    r.check(any(s[0] == "done" for s in ros.statuses), f"landed and disarmed expected; saw {ros.statuses}")
    # The hold is BRAKE: LOITER flies by the pilot's sticks, and this vehicle has no RC.
    r.check([176, float(BRAKE)] in [[c[0], c[2]] for c in commands] and [176, float(LOITER)] not in [[c[0], c[2]] for c in commands], "BRAKE, not LOITER, expected after the setpoints stopped")
    r.check(not veh.armed, "the vehicle was left armed")
    r.data.update(states=ros.statuses, commands=sorted(set(names)), latency_ms=quantiles(latencies), heartbeat_gap_ms=quantiles([g * 1e3 for g in gaps]), asked=[list(a) for a in asked])
    return r


def push(args):
    """Plays a planner gone wrong: a setpoint at (x, y, z) in map, at 50 Hz."""
    ct = msgtypes.CycloneTypes(msgtypes.typestore()[1])
    dp = DomainParticipant(0)
    w = DataWriter(dp, Topic(dp, rt("planner/setpoint"), ct.get("shepherd_msgs/msg/TrajectorySetpoint")), qos=RELIABLE)
    r = Report()
    r.check(wait_matched(w), "no bridge took our setpoints")
    nan = float("nan")
    end = time.time() + args.seconds
    n = 0
    while time.time() < end:
        if n == 10 and args.ready:
            open(args.ready, "w").close()  # writing: whoever waits may stop the real planner
        w.write(ct.get("shepherd_msgs/msg/TrajectorySetpoint")(header=stamp(ct, 0.0), position=[args.x, args.y, args.z], velocity=[nan, nan, nan], yaw=nan))
        n += 1
        time.sleep(0.02)
    r.data["written"] = n
    return r


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("push")
    c.add_argument("--x", type=float, required=True)
    c.add_argument("--y", type=float, required=True)
    c.add_argument("--z", type=float, default=CRUISE)
    c.add_argument("--seconds", type=float, default=10.0)
    c.add_argument("--ready", default="", help="a file made once the setpoints flow")
    a = sub.add_parser("px4")
    a.add_argument("--seconds", type=float, default=40.0)
    a.add_argument("--release", default="1.16", choices=["1.15", "1.16", "1.17", "1.18"], help="the PX4 release emulated: its topic names and message layouts")
    a.add_argument("--battery-low-after", type=float, default=None, help="the battery falls to 10 %% this many seconds into the game")
    a.add_argument("--boot-s", type=float, default=None, help="how long before the peer started PX4 booted (default: 5 to 65 s, drawn)")
    a.add_argument("--synct", type=int, default=1, choices=[0, 1], help="UXRCE_DDS_SYNCT: 1 (PX4's default) stamps on the agent's clock and timesync_status; 0 PX4's boot clock")
    a.add_argument("--system-id", type=int, default=2, help="MAV_SYS_ID (PX4 SITL instance N is N + 1; rarely 1 beside another vehicle)")
    b = sub.add_parser("mavlink")
    b.add_argument("--seconds", type=float, default=40.0)
    b.add_argument("--port", type=int, default=14550)
    b.add_argument("--legacy-streams", action="store_true", help="refuse SET_MESSAGE_INTERVAL (an autopilot with stream groups only)")
    b.add_argument("--system-id", type=int, default=1, help="SYSID_THISMAV (ArduPilot's default is 1)")
    b.add_argument("--boot-s", type=float, default=None, help="how long before the peer started the autopilot booted (default: 5 to 65 s, drawn)")
    for p in (a, b):
        p.add_argument("--ns", default="", help="the bridge's namespace (its topics are under it)")
    args = ap.parse_args()
    global NS
    NS = getattr(args, "ns", "").strip("/")
    r = {"px4": px4, "mavlink": mavlink, "push": push}[args.cmd](args)
    r.data["errors"] = r.errors
    print(json.dumps(r.data))
    sys.exit(1 if r.errors else 0)


if __name__ == "__main__":
    main()
