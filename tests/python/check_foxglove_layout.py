#!/usr/bin/env python3
"""Check a Foxglove layout against a real recording: every topic and message path the layout
names exists in FILE.mcap and resolves, in the decoded messages, to what its panel needs.

usage: check_foxglove_layout.py LAYOUT.json FILE.mcap

- Plot paths (`/topic.field.sub[i]`, `[:]` in index mode) resolve to numbers in every message of
  the topic; a timestamp plot with timestampMethod headerStamp needs a `header.stamp`.
- RawMessages topic paths resolve in at least one message.
- 3D panel topics are PointCloud2 recordings whose colorField is one of the cloud's fields.
- The layout tree names only panels that have a configuration, and every panel is in the tree.
Prints one `ok - ...` line per checked path and exits non-zero on any failure.
"""
import json
import re
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

STEP = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[(?:\d+|:)\])*)$")
INDEX = re.compile(r"\[(\d+|:)\]")


def read(path):
    """{topic: (schema name, [decoded messages])}."""
    got = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            got.setdefault(channel.topic, (schema.name, []))[1].append(decoded)
    return got


def split_path(path, topics):
    """(topic, [field steps]) for the longest recorded topic that `path` starts with."""
    for topic in sorted(topics, key=len, reverse=True):
        if path == topic:
            return topic, []
        if path.startswith(topic + "."):
            return topic, path[len(topic) + 1 :].split(".")
    raise KeyError(f"no recorded topic in '{path}' (recorded: {sorted(topics)})")


def resolve(message, steps):
    """The values a message path picks from one message (a list: `[:]` fans out)."""
    values = [message]
    for step in steps:
        m = STEP.match(step)
        if not m:
            raise KeyError(f"bad path step '{step}'")
        name, indices = m.group(1), INDEX.findall(m.group(2))
        nxt = []
        for v in values:
            if not hasattr(v, name):
                raise KeyError(f"no field '{name}' in {type(v).__name__}")
            nxt.append(getattr(v, name))
        values = nxt
        for index in indices:
            nxt = []
            for v in values:
                if not isinstance(v, (list, tuple, bytes)):
                    raise KeyError(f"'{name}' is not an array")
                if index == ":":
                    nxt.extend(v)
                elif int(index) < len(v):
                    nxt.append(v[int(index)])
                else:
                    raise KeyError(f"'{name}[{index}]' is past the array's {len(v)} entries")
            values = nxt
    return values


def is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def panels(node):
    if isinstance(node, str):
        return [node]
    return panels(node["first"]) + panels(node["second"])


def main():
    layout_path, mcap_path = sys.argv[1], sys.argv[2]
    layout = json.load(open(layout_path))
    got = read(mcap_path)
    errors = []
    checked = 0

    def check(panel, path, want_numbers, every=True):
        nonlocal checked
        try:
            topic, steps = split_path(path, got)
            messages = got[topic][1]
            results = [resolve(m, steps) for m in messages]
            if want_numbers:
                for r in results if every else results[-1:]:
                    if not r or not all(is_number(v) for v in r):
                        raise KeyError(f"'{path}' does not give numbers: {r[:3]}")
            checked += 1
            print(f"ok - {panel}: {path} ({len(messages)} messages)")
        except KeyError as e:
            errors.append(f"{panel}: {e}")

    config = layout["configById"]
    in_tree = panels(layout["layout"])
    for panel in in_tree:
        if panel not in config:
            errors.append(f"layout tree names '{panel}' without a configuration")
    for panel in config:
        if panel not in in_tree:
            errors.append(f"'{panel}' is configured but not in the layout tree")

    for panel, cfg in config.items():
        kind = panel.split("!")[0]
        if kind == "Plot":
            index_mode = cfg.get("xAxisVal") == "index"
            for p in cfg["paths"]:
                value = p["value"]
                if index_mode and not value.endswith("[:]"):
                    errors.append(f"{panel}: index-mode path '{value}' must end in [:]")
                check(panel, value, want_numbers=True)
                if not index_mode and p.get("timestampMethod") == "headerStamp":
                    topic, _ = split_path(value, got)
                    check(panel, f"{topic}.header.stamp.sec", want_numbers=True)
        elif kind == "RawMessages":
            check(panel, cfg["topicPath"], want_numbers=False)
        elif kind == "3D":
            if not cfg.get("topics"):
                errors.append(f"{panel}: no topics")
            for topic, settings in cfg.get("topics", {}).items():
                if topic not in got:
                    errors.append(f"{panel}: topic {topic} is not recorded")
                    continue
                schema, messages = got[topic]
                if schema != "sensor_msgs/msg/PointCloud2":
                    errors.append(f"{panel}: {topic} is {schema}, not a point cloud")
                    continue
                names = {f.name for f in messages[-1].fields}
                field = settings.get("colorField")
                if field is not None and field not in names:
                    errors.append(f"{panel}: colorField '{field}' not among {sorted(names)}")
                frames = {m.header.frame_id for m in messages}
                if cfg.get("followTf") not in frames:
                    errors.append(f"{panel}: followTf {cfg.get('followTf')!r} is not the cloud's frame {frames}")
                if not all(m.width > 0 and len(m.data) == m.width * m.point_step for m in messages):
                    errors.append(f"{panel}: {topic} has an empty or short cloud")
                checked += 1
                print(f"ok - {panel}: {topic} colour by {field}, frame {sorted(frames)}")
        else:
            errors.append(f"{panel}: panel kind '{kind}' is not checked by this script")

    for e in errors:
        print(f"FAIL - {e}")
    print(f"layout check: {checked} paths resolved, {len(errors)} problems")
    sys.exit(1 if errors or checked == 0 else 0)


if __name__ == "__main__":
    main()
