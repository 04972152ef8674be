#!/usr/bin/env python3
"""Decodes every message type the workbench speaks and sends it back, for the round-trip test:
for each type T, reads `rt/spg_echo/in/T` (Cyclone DDS), prints the decoded message as one JSON
line (`{"type": T, "message": {...}}`, field by field) and writes the same values, rebuilt
field by field, to `rt/spg_echo/out/T`. Prints `ready` once its readers and writers exist.
Runs until SIGTERM or `--seconds` pass.

Usage: echo.py [--domain D] [--seconds S]"""

import argparse
import dataclasses
import json
import os
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import ros2_msgs as M  # noqa: E402

TYPES = {
    "JointState": M.JointState,
    "Float64MultiArray": M.Float64MultiArray,
    "WrenchStamped": M.WrenchStamped,
    "String": M.String,
}


def rebuild(cls, value):
    """`value` (a decoded message) rebuilt field by field as a new `cls`."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        v = getattr(value, f.name)
        if dataclasses.is_dataclass(v):
            kwargs[f.name] = rebuild(type(v), v)
        elif isinstance(v, list):
            kwargs[f.name] = [rebuild(type(x), x) if dataclasses.is_dataclass(x) else x for x in v]
        else:
            kwargs[f.name] = v
    return cls(**kwargs)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--seconds", type=float, default=60.0)
    args = p.parse_args()
    dp = DomainParticipant(args.domain)
    pairs = []
    for name, cls in TYPES.items():
        r = DataReader(dp, Topic(dp, f"rt/spg_echo/in/{name}", cls), qos=M.qos(reliable=True))
        w = DataWriter(dp, Topic(dp, f"rt/spg_echo/out/{name}", cls), qos=M.qos(reliable=True))
        pairs.append((name, cls, r, w))
    print("ready", flush=True)
    end = time.time() + args.seconds
    while time.time() < end:
        for name, cls, r, w in pairs:
            for msg in r.take(N=10):
                if not isinstance(msg, cls):
                    continue  # a writer that went away (an invalid sample: its instance's state)
                print(json.dumps({"type": name, "message": dataclasses.asdict(msg)}), flush=True)
                w.write(rebuild(cls, msg))
        time.sleep(0.002)


if __name__ == "__main__":
    main()
