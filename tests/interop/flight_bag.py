"""Reads a game's bag with the Python `mcap` reader and `mcap-ros2-support` (types from the
schemas stored in the bag) and reports the flight: the supervisor's transitions, the last
arena estimate, PX4's mode and arming history, the last /drone/odom.

  flight_bag.py BAG_DIR     prints one JSON object"""

import json
import pathlib
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def secs(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def main():
    bag = pathlib.Path(sys.argv[1])
    out = {"transitions": [], "last_estimate": None, "px4": [], "last_odom_z": None}
    last_state = None
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for _schema, channel, _message, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            topic = channel.topic
            if topic == "/supervisor/status":
                key = (m.state, m.reason)
                if key != last_state:
                    out["transitions"].append({"t": secs(m.header.stamp), "state": m.state, "reason": m.reason, "armed": m.armed, "mode": m.vehicle_mode, "landed": m.landed})
                    last_state = key
            elif topic == "/arena/state":
                out["last_estimate"] = max(out["last_estimate"] or 0.0, secs(m.header.stamp))
            elif topic.startswith("/fmu/out/vehicle_status"):
                entry = {"t": m.timestamp * 1e-6, "armed": m.arming_state == 2, "nav_state": m.nav_state, "failsafe": m.failsafe}
                if not out["px4"] or {k: v for k, v in out["px4"][-1].items() if k != "t"} != {k: v for k, v in entry.items() if k != "t"}:
                    out["px4"].append(entry)
            elif topic == "/drone/odom":
                out["last_odom_z"] = m.pose.pose.position.z
    print(json.dumps(out))


if __name__ == "__main__":
    main()
