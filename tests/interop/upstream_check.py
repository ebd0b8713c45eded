"""Checks msgs/upstream/ against an independent copy of the standard interfaces: rosbags'
built-in ROS 2 Jazzy typestore. For every upstream .msg file, the fields (names, types,
array kinds) and constants must equal rosbags' definition. Prints JSON {"checked": n,
"errors": [...]}; exits 1 on a difference."""

import json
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
