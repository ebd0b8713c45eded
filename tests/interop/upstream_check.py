"""Checks msgs/upstream/ against independent copies: the standard interfaces against
rosbags' built-in ROS 2 Jazzy typestore (for every .msg file, the fields: names, types,
array kinds, and the constants must equal rosbags' definition); px4_msgs, which rosbags does
not carry, against the git blob ids of the PX4/px4_msgs commit they were copied from
(px4_msgs/UPSTREAM.json, px4_msgs_1_18/UPSTREAM.json: each vendored file, hashed as git hashes a blob, must be that
blob, byte for byte). Prints JSON {"checked": n, "errors": [...]}; exits 1 on a difference."""

import hashlib
import json
import pathlib
import sys

from rosbags.typesys import Stores, get_typestore

import msgtypes


def norm(node):
    kind, detail = node
    if isinstance(detail, tuple) and len(detail) == 2 and isinstance(detail[0], tuple):
        return (int(kind), norm(detail[0]), detail[1])
    if isinstance(detail, tuple):
        return (int(kind), detail[0])
    return (int(kind), detail)


def main():
    _store, ours = msgtypes.typestore()
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    errors, n = [], 0
    for name, path in msgtypes.msg_files():
        if name.startswith("shepherd_msgs/"):
            continue
        n += 1
        upstream = msgtypes.upstream_meta(pathlib.Path(path).parent.parent)
        if "blobs" in upstream:
            data = pathlib.Path(path).read_bytes()
            blob = hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()
            want = upstream["blobs"].get(pathlib.Path(path).name)
            if blob != want:
                errors.append(f"{name}: git blob {blob} is not {upstream['repository']}@{upstream['commit'][:8]}'s {want}")
            continue
        theirs = jazzy.fielddefs.get(name)
        if theirs is None:
            errors.append(f"{name}: not in rosbags' Jazzy store")
            continue
        oc, of = ours[name]
        tc, tf = theirs
        if not of:  # rosidl gives a constants-only message one uint8 member, as our generator does
            of = [("structure_needs_at_least_one_member", tf[0][1] if tf else None)]
        if [(f, norm(t)) for f, t in of] != [(f, norm(t)) for f, t in tf]:
            errors.append(f"{name}: fields {of} != Jazzy {tf}")
        if sorted((c[0], c[2]) for c in oc) != sorted((c[0], c[2]) for c in tc):
            errors.append(f"{name}: constants {oc} != Jazzy {tc}")
    print(json.dumps({"checked": n, "errors": errors}, indent=1))
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
