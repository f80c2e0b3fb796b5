#!/usr/bin/env python3
"""Open a silo-dem recording with `rosbags` and count the messages per topic.

usage: check_rosbags.py FILE.mcap BAG_DIR [EXPECTED.json]

Both the single .mcap file and the rosbag2 directory (metadata.yaml beside the .mcap) are opened
with rosbags' AnyReader; every message is read and deserialised. The counts per topic must be
the same in both, non-zero, agree with the bag's metadata.yaml, and (if EXPECTED.json is given,
same format as for check_mcap.py, or {"counts": {topic: n}}) equal the expected counts. Exits non-zero on failure.
"""
import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore
from verdict import report


def count(path):
    counts = {}
    # The standard types come from the Jazzy store; silo_dem types from the recording's schemas.
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, _timestamp, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    return counts


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    errors = []
    try:
        from_file = count(argv[1])
        from_dir = count(argv[2])
        with Rosbag2Reader(Path(argv[2])) as bag:
            # A declared topic with no messages (e.g. no parameter change before a kill) is
            # listed with count 0 but yields nothing to count.
            metadata_counts = {c.topic: c.msgcount for c in bag.connections if c.msgcount}
    except Exception as exc:
        print(f"FAIL: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print("mcap file:", from_file)
    print("bag dir:  ", from_dir)
    if from_file != from_dir:
        errors.append("counts differ between the .mcap and the bag directory")
    if metadata_counts != from_dir:
        errors.append(f"metadata.yaml counts {metadata_counts} differ from the messages read")
    if not from_file or any(v == 0 for v in from_file.values()):
        errors.append("a topic without messages")
    if len(argv) > 3:
        with open(argv[3]) as f:
            data = json.load(f)
        if "counts" in data:
            expected = data["counts"]
        else:
            expected = {t: len(v["messages"]) for t, v in data["topics"].items()}
        if expected != from_file:
            errors.append(f"expected counts {expected}")
    return report(errors)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
