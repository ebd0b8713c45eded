"""An independent DDS peer (Eclipse Cyclone DDS, the DDS under rmw_cyclonedds) standing in
for rclpy tools. Types come from the .msg files through rosbags' parser (msgtypes.py).

  peer.py observe --seconds S --nodes a,b,c   decode the node set's topics, list node names
  peer.py inject                               drive a free-running arena_estimator

Prints one JSON report; exits 1 if a check failed."""

import argparse
import json
import math
import sys
import pathlib
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from rosbags.typesys import get_types_from_msg

import msgtypes

# rmw_dds_common's discovery types (Iron and later: 16-byte Gid), defined here from their
# upstream .msg layouts, independently of the Rust side.
RMW_DDS_COMMON = {
    "rmw_dds_common/msg/Gid": "uint8[16] data\n",
    "rmw_dds_common/msg/NodeEntitiesInfo": "string<=256 node_namespace\nstring<=256 node_name\nGid[] reader_gid_seq\nGid[] writer_gid_seq\n",
    "rmw_dds_common/msg/ParticipantEntitiesInfo": "Gid gid\nNodeEntitiesInfo[] node_entities_info_seq\n",
}

RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000), Policy.Durability.Volatile)
# Keyless topic: every participant's announcement is a sample of the one instance, so keep many.
LATCHED = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100), Policy.Durability.TransientLocal)


def types():
    store, defs = msgtypes.typestore()
    for name, text in RMW_DDS_COMMON.items():
        defs.update(get_types_from_msg(text, name))
    return msgtypes.CycloneTypes(defs)


def finite(x):
    return isinstance(x, float) and math.isfinite(x)


class Report:
    def __init__(self):
        self.errors = []
        self.data = {}

    def check(self, ok, what):
        if not ok and len(self.errors) < 50:
            self.errors.append(what)

    def finish(self):
        self.data["errors"] = self.errors
        print(json.dumps(self.data, indent=1, sort_keys=True))
        sys.exit(1 if self.errors else 0)


def check_arena(r, m, last):
    r.check(m.header.frame_id == "map", f"arena state frame_id {m.header.frame_id!r}")
    stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
    r.check(stamp >= last, f"arena state stamp went back {last} -> {stamp}")
    for s in m.robots:
        r.check(0 <= s.id < 10, f"robot id {s.id}")
        r.check(all(finite(v) for v in (s.x, s.y, s.heading, s.turn_remaining, s.time_in_period)), f"non-finite robot field {s}")
        r.check(0.0 <= s.heading < 2 * math.pi + 1e-9, f"heading {s.heading}")
        r.check(0.0 <= s.time_in_period < 20.0, f"time_in_period {s.time_in_period}")
        r.check(finite(s.time_in_period_sigma) and s.time_in_period_sigma >= 0.0, f"time_in_period_sigma {s.time_in_period_sigma}")
        r.check(s.status in (0, 1, 2, 3), f"status {s.status}")
        r.check(isinstance(s.turning, bool), f"turning {s.turning!r}")
        r.check(-0.5 <= s.x <= 20.5 and -0.5 <= s.y <= 20.5, f"robot outside arena {s.x}, {s.y}")
    for o in m.obstacles:
        r.check(all(finite(v) for v in (o.x, o.y, o.vx, o.vy)), f"non-finite obstacle {o}")
    r.check(all(finite(v) for v in (m.drone_position.x, m.drone_position.y, m.drone_position.z)), "drone position")
    return stamp


def has_match(e):
    """Whether a writer has a matched subscription (a reader a matched publication).
    cyclonedds-python 11.0.1 asks for the count, then fills a list of that size, and indexes
    the second call's count into it: a match that arrives between the two calls raises
    IndexError (seen once in the suite). A count that grew is a match."""
    try:
        return bool(e.get_matched_subscriptions() if isinstance(e, DataWriter) else e.get_matched_publications())
    except IndexError:
        return True


def wait_matched(*entities, timeout=20.0):
    """Waits until every writer has a matched subscription and every reader a matched
    publication (instead of sleeping and hoping discovery is done)."""
    end = time.time() + timeout
    while time.time() < end:
        if all(has_match(e) for e in entities):
            return True
        time.sleep(0.02)
    return False


BEST_EFFORT = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5), Policy.Durability.Volatile)


def observe(args):
    ct = types()
    dp = DomainParticipant(0)
    readers = {
        "arena_state": DataReader(dp, Topic(dp, "rt/arena/state", ct.get("shepherd_msgs/msg/ArenaState")), qos=RELIABLE),
        "decision": DataReader(dp, Topic(dp, "rt/decider/decision", ct.get("shepherd_msgs/msg/Decision")), qos=RELIABLE),
        "odom": DataReader(dp, Topic(dp, "rt/drone/odom", ct.get("nav_msgs/msg/Odometry")), qos=RELIABLE),
        # As rclcpp's ClockQoS subscribes.
        "clock": DataReader(dp, Topic(dp, "rt/clock", ct.get("rosgraph_msgs/msg/Clock")), qos=BEST_EFFORT),
        # Transient local: matches only a publisher that keeps the last score for late joiners.
        "score": DataReader(dp, Topic(dp, "rt/sim/score", ct.get("shepherd_msgs/msg/GameScore")), qos=LATCHED),
    }
    # REP 105 frame tree: map -> odom on /tf_static (latched), odom -> base_link on /tf.
    tf_type = ct.get("tf2_msgs/msg/TFMessage")
    tf_static = DataReader(dp, Topic(dp, "rt/tf_static", tf_type), qos=LATCHED)
    tf = DataReader(dp, Topic(dp, "rt/tf", tf_type), qos=RELIABLE)
    edges = {}
    static_markers = None
    markers_type = ct.get("visualization_msgs/msg/MarkerArray")
    static_outline = 0
    started = time.time()
    discovery = DataReader(dp, Topic(dp, "ros_discovery_info", ct.get("rmw_dds_common/msg/ParticipantEntitiesInfo")), qos=LATCHED)
    # /rosout is transient-local: a late reader still gets each writer's last record.
    rosout = DataReader(dp, Topic(dp, "rt/rosout", ct.get("rcl_interfaces/msg/Log")), qos=LATCHED)
    logs = {}
    r = Report()
    counts = {k: 0 for k in readers}
    nodes = set()
    last_arena = last_clock = 0.0
    max_robots = 0
    actions = set()
    finished = False
    if args.ready:
        pathlib.Path(args.ready).write_text("ready")
    end = time.time() + args.seconds
    while time.time() < end and not finished:
        for name, rd in readers.items():
            for m in rd.take(N=1000):
                counts[name] += 1
                if name == "arena_state":
                    last_arena = check_arena(r, m, last_arena)
                    max_robots = max(max_robots, len(m.robots))
                elif name == "decision":
                    r.check(m.action in (0, 1, 2), f"action {m.action}")
                    r.check(m.policy in ("rollout", "paper-lut", "idle"), f"policy {m.policy!r}")
                    r.check(finite(m.predicted_delay) and m.predicted_delay >= 0.0, f"delay {m.predicted_delay}")
                    if m.has_target:
                        r.check(0 <= m.target < 10, f"target {m.target}")
                        actions.add(m.action)
                elif name == "odom":
                    r.check(m.header.frame_id == "odom" and m.child_frame_id == "base_link", f"odom frames (REP 105: odom, base_link) {m.header.frame_id!r} {m.child_frame_id!r}")
                    q = m.pose.pose.orientation
                    r.check(abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) < 1e-9, "odom quaternion not unit")
                    r.check(len(m.pose.covariance) == 36 and len(m.twist.covariance) == 36, "covariance length")
                elif name == "clock":
                    c = m.clock.sec + m.clock.nanosec * 1e-9
                    r.check(c >= last_clock, f"clock went back {last_clock} -> {c}")
                    last_clock = c
                elif name == "score":
                    r.check(m.herded + m.lost + m.stalled <= 10, f"score {m}")
                    finished = finished or m.finished
        for m in rosout.take(N=1000):
            if not hasattr(m, "level"):
                continue  # a writer that left (no data)
            r.check(m.level in (10, 20, 30, 40, 50), f"rosout level {m.level}")
            logs.setdefault(m.name, []).append(m.stamp.sec + m.stamp.nanosec * 1e-9)
        for rd, kind in ((tf_static, "static"), (tf, "dynamic")):
            for m in rd.take(N=1000):
                for t in m.transforms:
                    edges[(kind, t.header.frame_id, t.child_frame_id)] = edges.get((kind, t.header.frame_id, t.child_frame_id), 0) + 1
                    q = t.transform.rotation
                    r.check(abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) < 1e-9, f"{kind} transform {t.header.frame_id}->{t.child_frame_id}: rotation not unit")
        for m in discovery.take(N=100):
            for n in m.node_entities_info_seq:
                nodes.add(n.node_namespace.rstrip("/") + "/" + n.node_name)
        # A viewer that joins 3 s into the game still gets the arena outline, sent once at start.
        if static_markers is None and time.time() > started + 3.0:
            static_markers = DataReader(dp, Topic(dp, "rt/arena/static_markers", markers_type), qos=LATCHED)
        if static_markers is not None:
            for m in static_markers.take(N=10):
                static_outline += sum(1 for k in m.markers if k.ns == "arena" and k.header.frame_id == "map")
        time.sleep(0.02)
    for k, n in counts.items():
        r.check(n > 0, f"no {k} sample decoded")
    r.check(max_robots == 10, f"arena state never listed all 10 robots ({max_robots})")
    for n in args.nodes.split(","):
        r.check("/" + n in nodes, f"node /{n} not seen in ros_discovery_info (seen {sorted(nodes)})")
    # /rosout carries the nodes' logs, stamped with the system clock as rcutils does, also by
    # a node with use_sim_time (the decider).
    decider = logs.get("decider", [])
    r.check(len(decider) > 0, f"no /rosout record from decider (names seen: {sorted(logs)})")
    r.check(all(s > 1e9 for s in decider), f"/decider (use_sim_time) logs are not stamped with wall time: {decider[:3]}")
    plant = logs.get("sim_plant", [])
    r.check(len(plant) > 0 and all(s > 1e9 for s in plant), f"/sim_plant (wall clock) stamps: {plant[:3]}")
    r.check(edges.get(("static", "map", "odom"), 0) >= 1, f"no map -> odom on /tf_static (edges seen: {edges})")
    r.check(edges.get(("dynamic", "odom", "base_link"), 0) > 1000, f"odom -> base_link on /tf too rare (edges seen: {edges})")
    r.check(all(k[0] == "static" and k[1:] == ("map", "odom") or k[0] == "dynamic" and k[1:] == ("odom", "base_link") for k in edges), f"unexpected frame edges {edges}")
    r.check(static_outline >= 2, f"a late viewer got {static_outline} arena outline markers from /arena/static_markers (want the border and the green edge)")
    r.data.update(counts=counts, nodes=sorted(nodes), last_clock=last_clock, static_outline=static_outline, tf_edges={" ".join(k): v for k, v in edges.items()}, actions=sorted(actions), finished=finished,
                  rosout={k: len(v) for k, v in logs.items()})
    r.finish()


def rosout(args):
    """Reads /rosout (transient local, as rcl publishes it) for --seconds and reports, per
    logger name, the records' stamps (s) and messages."""
    ct = types()
    dp = DomainParticipant(0)
    rd = DataReader(dp, Topic(dp, "rt/rosout", ct.get("rcl_interfaces/msg/Log")), qos=LATCHED)
    if args.ready:
        pathlib.Path(args.ready).write_text("ready")
    seen = {}
    end = time.time() + args.seconds
    while time.time() < end:
        for m in rd.take(N=100):
            # A writer that leaves shows up as an invalid sample (no data).
            if not hasattr(m, "name"):
                continue
            seen.setdefault(m.name, []).append([m.stamp.sec + m.stamp.nanosec * 1e-9, m.msg])
        time.sleep(0.05)
    r = Report()
    r.data.update(records=seen)
    r.finish()


def inject(args):
    """Publishes detections and odometry to a free-running arena_estimator, good and bad,
    and checks it keeps estimating from the good ones."""
    ct = types()
    Det = ct.get("shepherd_msgs/msg/Detections")
    RDet = ct.get("shepherd_msgs/msg/RobotDetection")
    Odom = ct.get("nav_msgs/msg/Odometry")
    Header = ct.get("std_msgs/msg/Header")
    Time = ct.get("builtin_interfaces/msg/Time")
    dp = DomainParticipant(0)
    # Best effort, as sensor drivers, MAVROS and PX4 publish (SensorDataQoS): the estimator's
    # subscriptions must accept them (REP 2003).
    det_w = DataWriter(dp, Topic(dp, "rt/arena/detections", Det), qos=BEST_EFFORT)
    odom_w = DataWriter(dp, Topic(dp, "rt/drone/odom", Odom), qos=BEST_EFFORT)
    state_r = DataReader(dp, Topic(dp, "rt/arena/state", ct.get("shepherd_msgs/msg/ArenaState")), qos=RELIABLE)
    # A different layout under the same type name: a malformed sample for the node.
    import dataclasses
    import types as pytypes
    import cyclonedds.idl as idl
    import cyclonedds.idl.types as t

    def body(ns):
        ns["__annotations__"] = {"junk": t.uint8}

    Bad = dataclasses.dataclass(pytypes.new_class("Detections_", (idl.IdlStruct,), {"typename": "shepherd_msgs::msg::dds_::Detections_"}, body))
    dp2 = DomainParticipant(0)
    bad_w = DataWriter(dp2, Topic(dp2, "rt/arena/detections", Bad), qos=RELIABLE)
    r = Report()
    r.check(wait_matched(det_w, odom_w, state_r, bad_w), "the estimator's endpoints never matched ours")

    def stamp(t_s):
        return Header(stamp=Time(sec=int(t_s), nanosec=int(round((t_s - int(t_s)) * 1e9))), frame_id="map")

    def odom(t_s):
        o = Odom(header=stamp(t_s), child_frame_id="base_link", pose=ct.get("geometry_msgs/msg/PoseWithCovariance")(
            pose=ct.get("geometry_msgs/msg/Pose")(position=ct.get("geometry_msgs/msg/Point")(x=1.0, y=2.0, z=1.5), orientation=ct.get("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=[0.0] * 36), twist=ct.get("geometry_msgs/msg/TwistWithCovariance")(
            twist=ct.get("geometry_msgs/msg/Twist")(linear=ct.get("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=0.0), angular=ct.get("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=0.0)), covariance=[0.0] * 36))
        return o

    def latest_robot(t_s, rid, timeout=5.0):
        end = time.time() + timeout
        while time.time() < end:
            for m in state_r.take(N=1000):
                ts = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                if abs(ts - t_s) < 1e-6:
                    for s in m.robots:
                        if s.id == rid:
                            return s
            time.sleep(0.02)
        return None

    # 1. A good detection: the estimator picks robot 3 up where we put it.
    det_w.write(Det(header=stamp(1.0), robots=[RDet(id=3, x=5.0, y=5.0, heading=0.0)], obstacles=[], anonymous=[], footprints=[]))
    time.sleep(0.1)
    odom_w.write(odom(1.0))
    s = latest_robot(1.0, 3)
    r.check(s is not None and abs(s.x - 5.0) < 1e-9 and abs(s.y - 5.0) < 1e-9, f"robot 3 after first detection: {s}")
    # 2. Bad input: an unknown id, NaN fields, a malformed sample.
    det_w.write(Det(header=stamp(1.5), robots=[RDet(id=42, x=1.0, y=1.0, heading=0.0)], obstacles=[], anonymous=[], footprints=[]))
    det_w.write(Det(header=stamp(1.6), robots=[RDet(id=3, x=float("nan"), y=5.0, heading=0.0)], obstacles=[], anonymous=[], footprints=[]))
    bad_w.write(Bad(junk=7))
    time.sleep(0.3)
    # 2b. A detection in a camera frame (no transform known): dropped, named once.
    cam = stamp(1.7)
    cam.frame_id = "camera_optical"
    det_w.write(Det(header=cam, robots=[RDet(id=3, x=15.0, y=15.0, heading=0.0)], obstacles=[], anonymous=[], footprints=[]))
    det_w.write(Det(header=cam, robots=[RDet(id=3, x=15.0, y=15.0, heading=0.0)], obstacles=[], anonymous=[], footprints=[]))
    time.sleep(0.3)
    # 3. It keeps working: a later good detection moves robot 3's estimate towards it.
    det_w.write(Det(header=stamp(2.0), robots=[RDet(id=3, x=6.0, y=5.0, heading=0.0)], obstacles=[], anonymous=[], footprints=[]))
    time.sleep(0.1)
    odom_w.write(odom(2.0))
    s2 = latest_robot(2.0, 3)
    r.check(s2 is not None and 5.3 < s2.x < 6.0, f"robot 3 after the bad samples: {s2}")
    r.data.update(first=None if s is None else [s.x, s.y], after=None if s2 is None else [s2.x, s2.y])
    r.finish()


def params(args):
    """Gets and sets parameters of a node the way rmw_cyclonedds clients do: the request is
    prefixed with a (client guid, sequence number) header that the reply echoes."""
    import dataclasses
    import types as pytypes
    import cyclonedds.idl as idl
    import cyclonedds.idl.types as t

    ct = types()
    PV = ct.get("rcl_interfaces/msg/ParameterValue")
    Param = ct.get("rcl_interfaces/msg/Parameter")
    Result = ct.get("rcl_interfaces/msg/SetParametersResult")

    def struct(name, typename, fields):
        def body(ns):
            ns["__annotations__"] = dict(guid=t.uint64, seq=t.int64, **fields)
        return dataclasses.dataclass(pytypes.new_class(name, (idl.IdlStruct,), {"typename": typename}, body))

    GetReq = struct("GetParameters_Request_", "rcl_interfaces::srv::dds_::GetParameters_Request_", {"names": t.sequence[str]})
    GetResp = struct("GetParameters_Response_", "rcl_interfaces::srv::dds_::GetParameters_Response_", {"values": t.sequence[PV]})
    SetReq = struct("SetParameters_Request_", "rcl_interfaces::srv::dds_::SetParameters_Request_", {"parameters": t.sequence[Param]})
    SetResp = struct("SetParameters_Response_", "rcl_interfaces::srv::dds_::SetParameters_Response_", {"results": t.sequence[Result]})
    dp = DomainParticipant(0)
    node = args.node.strip("/")
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10), Policy.Durability.Volatile)
    get_w = DataWriter(dp, Topic(dp, f"rq/{node}/get_parametersRequest", GetReq), qos=qos)
    get_r = DataReader(dp, Topic(dp, f"rr/{node}/get_parametersReply", GetResp), qos=qos)
    set_w = DataWriter(dp, Topic(dp, f"rq/{node}/set_parametersRequest", SetReq), qos=qos)
    set_r = DataReader(dp, Topic(dp, f"rr/{node}/set_parametersReply", SetResp), qos=qos)
    guid = 0x0123456789ABCDEF
    seq = [0]

    def call(writer, reader, req_cls, **fields):
        seq[0] += 1
        end = time.time() + 10.0
        resend = 0.0
        while time.time() < end:
            if time.time() > resend:
                writer.write(req_cls(guid=guid, seq=seq[0], **fields))
                resend = time.time() + 1.0
            for m in reader.take(N=10):
                if m.guid == guid and m.seq == seq[0]:
                    return m
            time.sleep(0.02)
        return None

    def get(name):
        m = call(get_w, get_r, GetReq, names=[name])
        return None if m is None else m.values[0]

    def put(name, value):
        pv = PV(type=3, bool_value=False, integer_value=0, double_value=value, string_value="", byte_array_value=[], bool_array_value=[], integer_array_value=[], double_array_value=[], string_array_value=[])
        m = call(set_w, set_r, SetReq, parameters=[Param(name=name, value=pv)])
        return None if m is None else m.results[0]

    # /parameter_events as rclcpp's ParameterEventsQoS (reliable, volatile, keep last 1000).
    ev_r = DataReader(dp, Topic(dp, "rt/parameter_events", ct.get("rcl_interfaces/msg/ParameterEvent")),
                      qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000), Policy.Durability.Volatile))
    events = []

    def changed(name, value, timeout=5.0):
        """Whether an event of this node reports `name` changed to `value` within `timeout`."""
        end = time.time() + timeout
        while time.time() < end:
            events.extend(ev_r.take(N=100))
            for e in events:
                if e.node == "/" + node and any(p.name == name and p.value.double_value == value for p in e.changed_parameters):
                    return True
            time.sleep(0.05)
        return False

    r = Report()
    if not wait_matched(get_w, get_r, set_w, set_r, ev_r):
        r.check(False, "the node's parameter services or /parameter_events never matched")
        r.finish()
    v = get("estimator.position_gain")
    r.check(v is not None and v.type == 3 and v.double_value == 0.4, f"get estimator.position_gain: {v}")
    ok = put("estimator.position_gain", 0.55)
    r.check(ok is not None and ok.successful, f"set estimator.position_gain := 0.55: {ok}")
    v2 = get("estimator.position_gain")
    r.check(v2 is not None and v2.double_value == 0.55, f"get after set: {v2}")
    r.check(changed("estimator.position_gain", 0.55), f"no /parameter_events event for the accepted set (events seen: {len(events)})")
    bad = put("estimator.position_gain", 2.0)
    r.check(bad is not None and not bad.successful and "position_gain" in bad.reason, f"out-of-range set accepted: {bad}")
    r.check(not changed("estimator.position_gain", 2.0, timeout=1.0), "a refused set was published as a parameter event")
    ro = put("control_rate_hz", 25.0)
    r.check(ro is not None and not ro.successful and "read-only" in ro.reason, f"read-only set: {ro}")
    unknown = get("no_such_parameter")
    r.check(unknown is not None and unknown.type == 0, f"unknown parameter: {unknown}")
    r.data.update(first=None if v is None else v.double_value, after=None if v2 is None else v2.double_value,
                  rejected=None if bad is None else bad.reason, read_only=None if ro is None else ro.reason)
    r.finish()


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    o = sub.add_parser("observe")
    o.add_argument("--seconds", type=float, default=60.0)
    o.add_argument("--nodes", default="sim_plant,sim_sensor,arena_estimator,decider,trajectory_planner")
    o.add_argument("--ready", help="write this file once the readers exist")
    sub.add_parser("inject")
    ro = sub.add_parser("rosout")
    ro.add_argument("--seconds", type=float, default=10.0)
    ro.add_argument("--ready", help="write this file once the reader exists")
    p = sub.add_parser("params")
    p.add_argument("--node", default="arena_estimator")
    a = ap.parse_args()
    {"observe": observe, "inject": inject, "params": params, "rosout": rosout}[a.cmd](a)


if __name__ == "__main__":
    main()
