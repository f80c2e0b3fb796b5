#!/usr/bin/env python3
"""Check a recording rewritten by `silo-dem recover` with the `mcap` reader's default calls.

usage: check_recovered.py CUT.mcap RECOVERED.mcap SENT.jsonl

CUT.mcap is the recording cut by kill -9, SENT.jsonl what its writer queued (as for
check_mcap.py --truncated). The complete messages of CUT.mcap are found independently with the
streaming reader in file order (up to where it breaks off). RECOVERED.mcap must then open with
make_reader(...).get_summary() (summary, statistics, chunk indexes) and hand out with
iter_messages() and iter_decoded_messages(), in their default log-time order, exactly those
messages (same channels, schemas, times, bytes), each equal to the sent message of its index;
its statistics and its rosbag2 metadata record must count them. Exits non-zero on any failure.
"""
import re
import sys

from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory

from check_mcap import diff, plain, read_sent
from verdict import report


def complete_messages(path):
    """(topic, log_time, publish_time, data) of every message the streaming reader gets to."""
    out = []
    with open(path, "rb") as f:
        it = NonSeekingReader(f).iter_messages(log_time_order=False)
        while True:
            try:
                schema, channel, message = next(it)
            except StopIteration:
                break
            except Exception:  # the cut-off end
                break
            out.append((channel.topic, message.log_time, message.publish_time, bytes(message.data)))
    return out


def main(argv):
    if len(argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    cut, recovered, sent_path = argv[1:4]
    sent = read_sent(sent_path)
    want = complete_messages(cut)
    errors = []
    with open(recovered, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        if summary is None or summary.statistics is None or not summary.chunk_indexes:
            errors.append("no summary, statistics or chunk indexes")
        got = [(c.topic, m.log_time, m.publish_time, bytes(m.data)) for _, c, m in reader.iter_messages()]
        decoded = {}
        for schema, channel, message, msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append((schema.name, plain(msg)))
        rosbag2 = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    key = lambda m: (m[1], m[0])
    print(f"{cut}: {len(want)} complete messages; {recovered}: {len(got)} messages")
    if len(want) == 0:
        errors.append("the cut recording has no complete message: nothing was tested")
    if sorted(got, key=key) != sorted(want, key=key):
        errors.append("recovered messages differ from the complete messages of the cut file")
    if [m[1] for m in got] != sorted(m[1] for m in got):
        errors.append("iter_messages() is not in log-time order")
    for topic, items in sorted(decoded.items()):
        for i, ((type_name, h), w) in enumerate(zip(items, sent.get(topic, []))):
            d = diff(w["msg"], h, f"{topic}[{i}]") or (
                None if type_name == w["type"] else f"{topic}[{i}]: type {type_name}")
            if d:
                errors.append(d)
                break
        if len(items) > len(sent.get(topic, [])):
            errors.append(f"{topic}: {len(items)} decoded, {len(sent.get(topic, []))} sent")
        print(f"{topic}: {len(items)} messages decoded, equal to the sent ones")
    if summary is not None and summary.statistics is not None:
        counts = {summary.channels[k].topic: v
                  for k, v in summary.statistics.channel_message_counts.items() if v}
        have = {}
        for t, *_ in got:
            have[t] = have.get(t, 0) + 1
        if counts != have:
            errors.append(f"statistics {counts} != messages {have}")
    if len(rosbag2) != 1:
        errors.append(f"{len(rosbag2)} rosbag2 metadata records")
    else:
        # The top-level key (the per-topic and per-file counts are indented).
        count = re.search(r"^message_count: (\d+)$", rosbag2[0].metadata["serialized_metadata"], re.M)
        if count is None or int(count.group(1)) != len(got):
            errors.append(f"rosbag2 metadata counts {count and count.group(1)}, not {len(got)}")
    return report(errors)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
