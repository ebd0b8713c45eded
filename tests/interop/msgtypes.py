"""Message types built independently of the Rust code: the .msg files are parsed by
rosbags' parser, and Cyclone DDS (Python) types are generated from those definitions."""

import dataclasses
import json
import pathlib
import types as pytypes

import cyclonedds.idl as idl
import cyclonedds.idl.types as t
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.interfaces import Nodetype

ROOT = pathlib.Path(__file__).resolve().parents[2]
MSGS = ROOT / "msgs"


def msg_files():
    """(ros type name, path) of every .msg file of the interface package and its upstream layouts."""
    out = [(f"shepherd_msgs/msg/{p.stem}", p) for p in sorted((MSGS / "msg").glob("*.msg"))]
    for pkg in sorted((MSGS / "upstream").iterdir()):
        if pkg.is_dir():
            out += [(f"{pkg.name}/msg/{p.stem}", p) for p in sorted((pkg / "msg").glob("*.msg"))]
    return out


def srv_halves(store, defs):
    """Registers the request and response of every upstream .srv file (as the message types
    `pkg/msg/Name_Request` and `_Response`: rosbags resolves the field types of a .srv
    against its package's messages that way); returns (`pkg/srv/Name_Request`, registered
    name) pairs."""
    names = []
    halves = {}
    for pkg in sorted((MSGS / "upstream").iterdir()):
        for path in sorted((pkg / "srv").glob("*.srv")) if pkg.is_dir() else []:
            request, response = path.read_text().split("---")
            for half, text in (("Request", request), ("Response", response)):
                registered = f"{pkg.name}/msg/{path.stem}_{half}"
                halves.update(get_types_from_msg(text, registered))
                names.append((f"{pkg.name}/srv/{path.stem}_{half}", registered))
    store.register(halves)
    defs.update(halves)
    return names


def typestore():
    """A rosbags typestore holding exactly our .msg definitions."""
    store = get_typestore(Stores.EMPTY)
    defs = {}
    for name, path in msg_files():
        defs.update(get_types_from_msg(path.read_text(), name))
    store.register(defs)
    return store, defs


_BASE = {
    "bool": bool, "byte": t.uint8, "char": t.uint8, "int8": t.int8, "uint8": t.uint8,
    "int16": t.int16, "uint16": t.uint16, "int32": t.int32, "uint32": t.uint32,
    "int64": t.int64, "uint64": t.uint64, "float32": t.float32, "float64": t.float64, "string": str,
}


def upstream_meta(pkg_dir):
    """A vendored directory's UPSTREAM.json (provenance), or {} for one with none."""
    path = pkg_dir / "UPSTREAM.json"
    return json.loads(path.read_text()) if path.exists() else {}


def ros_package(name):
    """The ROS package of a registered name's directory: a directory of another release's
    layouts (px4_msgs_1_18) names its package ("px4_msgs") in UPSTREAM.json."""
    pkg = name.split("/")[0]
    return upstream_meta(MSGS / "upstream" / pkg).get("package", pkg) if (MSGS / "upstream" / pkg).is_dir() else pkg


def dds_name(ros_name):
    _pkg, kind, name = ros_name.split("/")
    return f"{ros_package(ros_name)}::{kind}::dds_::{name}_"


class CycloneTypes:
    """Cyclone DDS IdlStruct classes for every registered ROS type, built from field defs."""

    def __init__(self, defs):
        self.defs = defs
        self.classes = {}

    def field_type(self, node):
        kind, detail = node
        if kind == Nodetype.BASE:
            return _BASE[detail[0]]
        if kind == Nodetype.NAME:
            return self.get(detail)
        if kind == Nodetype.ARRAY:
            inner, n = detail
            return t.array[self.field_type(inner), n]
        if kind == Nodetype.SEQUENCE:
            inner, _bound = detail
            return t.sequence[self.field_type(inner)]
        raise ValueError(f"unsupported field {node}")

    def get(self, ros_name):
        if ros_name in self.classes:
            return self.classes[ros_name]
        _consts, fields = self.defs[ros_name]
        annotations = {name: self.field_type(node) for name, node in fields}
        cls_name = ros_name.split("/")[-1] + "_"

        def body(ns):
            ns["__annotations__"] = annotations

        cls = pytypes.new_class(cls_name, (idl.IdlStruct,), {"typename": dds_name(ros_name)}, body)
        cls = dataclasses.dataclass(cls)
        self.classes[ros_name] = cls
        return cls
