"""Reads a bag with independent readers and checks it the way ROS tools would:
the Python `mcap` reader with `mcap-ros2-support` decodes every message; `rosbags`' AnyReader
opens the bag directory and deserializes every message; counts equal metadata.yaml; log
times never go backwards per topic; starting_time and duration are exact.

  readbag.py BAG_DIR     prints a JSON report; exits 1 if a check failed"""

import collections
import json
import pathlib
import sys

from ruamel.yaml import YAML  # a dependency of rosbags
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader


def main():
    bag = pathlib.Path(sys.argv[1])
    errors = []
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    mcap_file = bag / meta["relative_file_paths"][0]
    counts = collections.Counter()
    last = {}
    times = []
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        if header.profile != "ros2":
            errors.append(f"profile {header.profile!r}")
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            counts[channel.topic] += 1
            if channel.message_encoding != "cdr" or schema.encoding != "ros2msg":
                errors.append(f"{channel.topic}: encodings {channel.message_encoding}/{schema.encoding}")
            if "offered_qos_profiles" not in channel.metadata:
                errors.append(f"{channel.topic}: no offered_qos_profiles")
            if message.log_time < last.get(channel.topic, 0):
                errors.append(f"{channel.topic}: log time went back")
            last[channel.topic] = message.log_time
            times.append(message.log_time)
            if decoded is None:
                errors.append(f"{channel.topic}: not decoded")
        stats = reader.get_summary().statistics
    meta_counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    # metadata.yaml also lists topics that saw no message.
    if {t: counts.get(t, 0) for t in meta_counts} != meta_counts or set(counts) - set(meta_counts):
        errors.append(f"counts differ: mcap {dict(counts)} vs metadata {meta_counts}")
    if sum(counts.values()) != meta["message_count"] or stats.message_count != meta["message_count"]:
        errors.append(f"total {sum(counts.values())} / statistics {stats.message_count} vs metadata {meta['message_count']}")
    if times:
        if meta["starting_time"]["nanoseconds_since_epoch"] != min(times):
            errors.append("starting_time is not the first log time")
        if meta["duration"]["nanoseconds"] != max(times) - min(times):
            errors.append("duration is not last - first log time")
    rb = collections.Counter()
    with AnyReader([bag]) as r:
        for conn, _t, raw in r.messages():
            r.deserialize(raw, conn.msgtype)
            rb[conn.topic] += 1
    if {t: rb.get(t, 0) for t in meta_counts} != meta_counts:
        errors.append(f"rosbags read {dict(rb)} vs metadata {meta_counts}")
    print(json.dumps({"errors": errors[:20], "messages": sum(counts.values()), "topics": sorted(counts)}, indent=1))
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
