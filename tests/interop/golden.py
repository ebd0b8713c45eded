"""Golden CDR vectors: for every message type of msgs/ (and the upstream layouts) and every
half of every service type, a deterministic sample value and the bytes rosbags' CDR
serializer makes of it, from the .msg/.srv definitions alone; and for each type a second,
"empty" value (every sequence empty, every string ""). Prints JSON
{type: {"value": {...}, "cdr": hex}, "type#empty": {...}}."""

import json
import sys

import numpy as np
from rosbags.interfaces import Nodetype

import msgtypes

INTS = {"byte": (0, 255), "char": (0, 255), "int8": (-128, 127), "uint8": (0, 255), "int16": (-32768, 32767), "uint16": (0, 65535),
        "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1), "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1)}
NP = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8, "int16": np.int16, "uint16": np.uint16,
      "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64}


class Gen:
    def __init__(self, store, defs, empty=False):
        self.store, self.defs, self.k, self.empty = store, defs, 0, empty

    def base(self, name):
        self.k += 1
        k = self.k
        if name == "bool":
            return k % 2 == 0
        if name in INTS:
            lo, hi = INTS[name]
            return lo + (k * 2654435761) % (hi - lo + 1) if hi - lo < 2**32 else (k * 0x9E3779B97F4A7C15) % (hi - lo + 1) + lo
        if name in ("float32", "float64"):
            return k * 0.125 - 7.0
        if name == "string":
            return "" if self.empty else "s" * (k % 5) + str(k)
        raise ValueError(name)

    def node(self, node):
        """(json value, rosbags value)"""
        kind, detail = node
        if kind == Nodetype.BASE:
            v = self.base(detail[0])
            return v, v
        if kind == Nodetype.NAME:
            return self.message(detail)
        inner, n = detail
        if kind == Nodetype.SEQUENCE:
            n = 0 if self.empty else (self.k % 3) + 1
        pairs = [self.node(inner) for _ in range(n)]
        js = [p[0] for p in pairs]
        if inner[0] == Nodetype.BASE and inner[1][0] != "string":
            return js, np.array(js, dtype=NP[inner[1][0]])
        return js, [p[1] for p in pairs]

    def message(self, name):
        _consts, fields = self.defs[name]
        js, rb = {}, {}
        for fname, node in fields:
            js[fname], rb[fname] = self.node(node)
        return js, self.store.types[name](**rb)


def main():
    store, defs = msgtypes.typestore()
    out = {}
    names = [(name, name) for name, _path in msgtypes.msg_files()] + msgtypes.srv_halves(store, defs)
    for name, registered in names:
        for key, empty in ((name, False), (name + "#empty", True)):
            js, msg = Gen(store, defs, empty).message(registered)
            out[key] = {"value": js, "cdr": bytes(store.serialize_cdr(msg, registered)).hex()}
    json.dump(out, sys.stdout, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
