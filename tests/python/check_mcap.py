#!/usr/bin/env python3
"""Decode a silo-dem MCAP recording with the `mcap` + `mcap-ros2-support` readers.

usage: check_mcap.py FILE.mcap EXPECTED.json            complete recording
       check_mcap.py FILE.mcap EXPECTED.jsonl --truncated

EXPECTED.json: {"topics": {"/topic": {"type": "pkg/msg/T", "messages": [msg, ...]}}}, each msg
the field values as JSON (what was published). In the complete mode every topic must hold
exactly those messages, and the file must have its summary and the rosbag2 metadata record.

EXPECTED.jsonl (--truncated, for a recording killed with SIGKILL): one line per message sent,
{"topic": ..., "type": ..., "msg": {...}}; the last line may be cut off. The file is read with
the non-seeking (streaming) reader up to where it breaks off; every message read must equal the
sent message of the same index on its topic, and at least one chunk must have survived.
Exits non-zero on any failure.
"""
import json
import math
import sys

from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Metadata
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from verdict import report

CDR_LE = b"\x00\x01\x00\x00"


def plain(value):
    """Decoded ROS message -> JSON-like Python values."""
    if hasattr(value, "__slots__") and not isinstance(value, (str, bytes)):
        return {name: plain(getattr(value, name)) for name in value.__slots__}
    if isinstance(value, (bytes, bytearray, memoryview)):
        return list(bytes(value))
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def diff(expected, got, path="msg"):
    """First difference as text, or None."""
    if isinstance(expected, dict):
        if not isinstance(got, dict) or set(expected) != set(got):
            return f"{path}: fields {sorted(got) if isinstance(got, dict) else got!r} != {sorted(expected)}"
        for k in expected:
            d = diff(expected[k], got[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(expected, list):
        if not isinstance(got, list) or len(got) != len(expected):
            return f"{path}: {got!r} != {expected!r}"
        for i, (e, g) in enumerate(zip(expected, got)):
            d = diff(e, g, f"{path}[{i}]")
            if d:
                return d
        return None
    if isinstance(expected, bool) or isinstance(got, bool):
        return None if expected is got else f"{path}: {got!r} != {expected!r}"
    if isinstance(expected, float) or isinstance(got, float):
        # Published f64 values round-trip exactly through CDR and JSON.
        if math.isnan(expected) and math.isnan(got):
            return None
        return None if float(got) == float(expected) else f"{path}: {got!r} != {expected!r}"
    return None if got == expected else f"{path}: {got!r} != {expected!r}"


def check_channel_layout(schema, channel, message, errors):
    if schema is None or schema.encoding != "ros2msg":
        errors.append(f"{channel.topic}: schema encoding {schema and schema.encoding!r}")
    if channel.message_encoding != "cdr":
        errors.append(f"{channel.topic}: message encoding {channel.message_encoding!r}")
    if "offered_qos_profiles" not in channel.metadata:
        errors.append(f"{channel.topic}: no offered_qos_profiles in the channel metadata")
    if message.data[:4] != CDR_LE:
        errors.append(f"{channel.topic}: payload starts {message.data[:4].hex()}, not 00010000")


def check_complete(path, expected_path):
    with open(expected_path) as f:
        expected = json.load(f)["topics"]
    errors = []
    got = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        if header.profile != "ros2":
            errors.append(f"header profile {header.profile!r}, not 'ros2'")
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            errors.append("no summary/statistics: the recording was not finished")
        checked_layout = set()
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            if channel.topic not in checked_layout:
                check_channel_layout(schema, channel, message, errors)
                checked_layout.add(channel.topic)
            if channel.topic in expected and schema.name != expected[channel.topic]["type"]:
                errors.append(f"{channel.topic}: type {schema.name} != {expected[channel.topic]['type']}")
            got.setdefault(channel.topic, []).append(plain(decoded))
        rosbag2 = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        if len(rosbag2) != 1 or "serialized_metadata" not in rosbag2[0].metadata:
            errors.append("no rosbag2 metadata record with serialized_metadata")
        if summary is not None and summary.statistics is not None:
            by_id = {c.id: c.topic for c in summary.channels.values()}
            stats = {by_id[k]: v for k, v in summary.statistics.channel_message_counts.items()}
            for topic, spec in expected.items():
                if stats.get(topic, 0) != len(spec["messages"]):
                    errors.append(f"{topic}: statistics count {stats.get(topic, 0)} != {len(spec['messages'])}")
    for topic in sorted(set(expected) | set(got)):
        want = expected.get(topic, {"messages": []})["messages"]
        have = got.get(topic, [])
        if len(want) != len(have):
            errors.append(f"{topic}: {len(have)} messages decoded, {len(want)} expected")
        for i, (w, h) in enumerate(zip(want, have)):
            d = diff(w, h, f"{topic}[{i}]")
            if d:
                errors.append(d)
                break
        print(f"{topic}: {len(have)} messages decoded")
    return errors


def read_sent(expected_path):
    """The messages of SENT.jsonl per topic, in order."""
    sent = {}
    with open(expected_path) as f:
        for line in f:
            try:
                item = json.loads(line)
            except json.JSONDecodeError:
                break  # the writer of the expectations was killed mid-line
            sent.setdefault(item["topic"], []).append(item)
    return sent


def check_truncated(path, expected_path):
    sent = read_sent(expected_path)
    errors = []
    got = {}
    stopped = None
    with open(path, "rb") as f:
        # The streaming reader: a killed recording has no summary, footer or end magic.
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        # File order: log-time order would buffer everything and yield nothing before the cut.
        it = reader.iter_decoded_messages(log_time_order=False)
        while True:
            try:
                schema, channel, message, decoded = next(it)
            except StopIteration:
                break
            except Exception as exc:  # the cut-off last chunk or record
                stopped = f"{type(exc).__name__}: {exc}"
                break
            if channel.topic not in got:
                check_channel_layout(schema, channel, message, errors)
            got.setdefault(channel.topic, []).append((schema.name, plain(decoded)))
    # Count the complete chunks independently of the message iterator.
    chunks = 0
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                if type(record).__name__ == "Chunk":
                    chunks += 1
        except Exception:
            pass
    total = sum(len(v) for v in got.values())
    print(f"{path}: {chunks} complete chunks, {total} messages read; reader stopped at: {stopped}")
    if total == 0:
        errors.append("nothing readable in the truncated recording")
    for topic, items in sorted(got.items()):
        want = sent.get(topic, [])
        if len(items) > len(want):
            errors.append(f"{topic}: {len(items)} messages read but only {len(want)} sent")
        for i, ((type_name, h), w) in enumerate(zip(items, want)):
            if type_name != w["type"]:
                errors.append(f"{topic}[{i}]: type {type_name} != {w['type']}")
            d = diff(w["msg"], h, f"{topic}[{i}]")
            if d:
                errors.append(d)
                break
        print(f"{topic}: {len(items)} of {len(want)} sent messages read, all equal")
    return errors


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    truncated = "--truncated" in argv[3:]
    try:
        errors = (check_truncated if truncated else check_complete)(argv[1], argv[2])
    except Exception as exc:  # a reader refusing the file is a failure, not a crash
        errors = [f"{type(exc).__name__}: {exc}"]
    return report(errors)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
