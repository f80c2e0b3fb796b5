#!/usr/bin/env python3
"""Check a recording made by `silo-dem simulate --record` with the `mcap` + `mcap-ros2-support`
readers, against what the same run wrote itself.

usage: check_simulate.py FILE.mcap OUT_DIR [--change KEY=VALUE] [--particles]
       check_simulate.py FILE.mcap --truncated --initial N --interval S

Complete mode: the file is finished (summary, statistics, rosbag2 metadata record); every message
decodes; there is one wall_pressure, discharge_rate, insert and /clock message per row of
OUT_DIR/timeseries.csv, with the same values (pressures per segment and wall, discharge counts
and rates, insert angle, height and force), header stamps at the rows' times; the first
/parameter_events message lists every parameter with the values of summary.json's config.
--change KEY=VALUE: a later /parameter_events message changes KEY to VALUE, and ~/insert shows the
new target from then on (the old one before) with the insert moving towards it.
--particles: the particle cloud was recorded.

Truncated mode (a recording killed with SIGKILL): read with the streaming reader up to where the
file breaks off; at least one chunk survived; what was read is consistent: stamps one output
interval apart, log times monotonic, discharge counts monotonic and bounded by N particles, the
i-th messages of the telemetry topics share their stamp. Prints `COUNTS {json}` (messages per topic).
Exits non-zero on any failure.
"""
import csv
import json
import math
import sys

from mcap.reader import NonSeekingReader, make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from verdict import report

NODE = "/silo_dem"
WALL, DISCHARGE, INSERT, PARTICLES = (f"{NODE}/{t}" for t in ("wall_pressure", "discharge_rate", "insert", "particles"))
CLOCK, EVENTS = "/clock", "/parameter_events"
CDR_LE = b"\x00\x01\x00\x00"


def stamp(t):
    return t.sec + 1e-9 * t.nanosec


def stamp_ns(t):
    return t.sec * 1_000_000_000 + t.nanosec


def header_time(topic, msg):
    if topic == CLOCK:
        return stamp_ns(msg.clock)
    if topic == EVENTS:
        return stamp_ns(msg.stamp)
    return stamp_ns(msg.header.stamp)


def read_all(path, errors, streaming):
    """{topic: [(log_time, decoded)]} in file order, and where reading stopped (or None)."""
    got = {}
    stopped = None
    with open(path, "rb") as f:
        if streaming:
            reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        else:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            if reader.get_header().profile != "ros2":
                errors.append("header profile is not ros2")
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                errors.append("no summary/statistics: the recording was not finished")
            if not [m for m in reader.iter_metadata() if m.name == "rosbag2"]:
                errors.append("no rosbag2 metadata record")
        it = reader.iter_decoded_messages(log_time_order=False)
        while True:
            try:
                schema, channel, message, decoded = next(it)
            except StopIteration:
                break
            except Exception as exc:  # the cut-off end of a killed recording
                if not streaming:
                    raise
                stopped = f"{type(exc).__name__}: {exc}"
                break
            if channel.message_encoding != "cdr" or schema.encoding != "ros2msg" or message.data[:4] != CDR_LE:
                errors.append(f"{channel.topic}: not ros2msg/cdr with the CDR_LE header")
            got.setdefault(channel.topic, []).append((message.log_time, decoded))
    return got, stopped


def check_monotonic(got, errors):
    for topic, items in got.items():
        logs = [t for t, _ in items]
        if any(b < a for a, b in zip(logs, logs[1:])):
            errors.append(f"{topic}: log times go backwards")
        if logs and logs[0] < 1_500_000_000 * 10**9:
            errors.append(f"{topic}: log time {logs[0]} is not a wall time")
        if topic in (WALL, DISCHARGE, INSERT, CLOCK):
            stamps = [header_time(topic, m) for _, m in items]
            if any(b <= a for a, b in zip(stamps, stamps[1:])):
                errors.append(f"{topic}: header stamps not increasing")
            # Simulation time, not wall time.
            if stamps and stamps[-1] > 10**9 * 10**6:
                errors.append(f"{topic}: header stamp {stamps[-1]} looks like wall time")


def check_counts(got, initial, errors):
    d = [m for _, m in got.get(DISCHARGE, [])]
    cum = [m.cumulative_particles for m in d]
    left = [m.particles_in_silo for m in d]
    if any(b < a for a, b in zip(cum, cum[1:])):
        errors.append("cumulative_particles decreases")
    if any(b > a for a, b in zip(left, left[1:])):
        errors.append("particles_in_silo increases")
    for m in d:
        if m.cumulative_particles + m.particles_in_silo > initial:
            errors.append(f"discharged {m.cumulative_particles} + in silo {m.particles_in_silo} > {initial}")
            break
        if m.particles_per_s < 0 or m.mass_kg_per_s < 0 or not math.isfinite(m.particles_per_s):
            errors.append(f"bad rate {m.particles_per_s}")
            break


def flatten(prefix, value, out):
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(f"{prefix}.{k}" if prefix else k, v, out)
    else:
        out[prefix] = value


def parameter_value(p):
    v = p.value
    return {1: v.bool_value, 2: v.integer_value, 3: v.double_value, 4: v.string_value,
            8: list(v.double_array_value)}.get(v.type, ("type", v.type))


def same(a, b):
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) == float(b)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def check_complete(path, out_dir, change, particles):
    errors = []
    got, _ = read_all(path, errors, streaming=False)
    with open(f"{out_dir}/timeseries.csv") as f:
        rows = list(csv.DictReader(f))
    with open(f"{out_dir}/summary.json") as f:
        summary = json.load(f)
    check_monotonic(got, errors)
    check_counts(got, summary["initial_particles"], errors)
    wall, dis, ins, clock = ([m for _, m in got.get(t, [])] for t in (WALL, DISCHARGE, INSERT, CLOCK))
    for topic, msgs in ((WALL, wall), (DISCHARGE, dis), (INSERT, ins), (CLOCK, clock)):
        if len(msgs) != len(rows):
            errors.append(f"{topic}: {len(msgs)} messages, timeseries.csv has {len(rows)} rows")
    if not rows:
        errors.append("timeseries.csv has no rows")
    offset = None
    for i, (row, w, d, n, c) in enumerate(zip(rows, wall, dis, ins, clock)):
        t = float(row["time_s"])
        offset = stamp(w.header.stamp) - t if offset is None else offset
        if abs(stamp(w.header.stamp) - t - offset) > 5e-9:
            errors.append(f"row {i}: stamp {stamp(w.header.stamp)} vs time {t} (offset {offset})")
        for m in (d.header, n.header):
            if stamp_ns(m.stamp) != stamp_ns(w.header.stamp):
                errors.append(f"row {i}: telemetry stamps differ")
        if stamp_ns(c.clock) != stamp_ns(w.header.stamp):
            errors.append(f"row {i}: /clock {stamp_ns(c.clock)} != stamp {stamp_ns(w.header.stamp)}")
        segments = len(w.left_pressure_pa)
        want_left = [float(row[f"left_s{k}_pa"]) for k in range(1, segments + 1)]
        want_right = [float(row[f"right_s{k}_pa"]) for k in range(1, segments + 1)]
        if list(w.left_pressure_pa) != want_left or list(w.right_pressure_pa) != want_right:
            errors.append(f"row {i}: pressures differ: {list(w.left_pressure_pa)} vs {want_left}")
        checks = [
            (d.cumulative_particles, int(row["discharged_particles"]), "discharged_particles"),
            (d.particles_in_silo, int(row["particles_in_silo"]), "particles_in_silo"),
            (d.particles_per_s, float(row["particles_per_s"]), "particles_per_s"),
            (d.mass_kg_per_s, float(row["mass_kg_per_s"]), "mass_kg_per_s"),
            (d.cumulative_mass_kg, float(row["discharged_mass_kg"]), "discharged_mass_kg"),
            (n.vertex_angle_deg, float(row["insert_vertex_angle_deg"]), "insert_vertex_angle_deg"),
            (n.height_above_orifice_m, float(row["insert_height_m"]), "insert_height_m"),
            (n.force_n.z, float(row["insert_force_z_n"]), "insert_force_z_n"),
        ]
        for have, want, name in checks:
            if have != want:
                errors.append(f"row {i}: {name} recorded {have!r}, timeseries.csv {want!r}")
    if dis and dis[-1].cumulative_particles > summary["discharged_particles"]:
        errors.append("more discharged in the recording than in summary.json")
    # Start event: every parameter, with the run's configuration values.
    events = [m for _, m in got.get(EVENTS, [])]
    # summary.json has the configuration at the end: the start event's, changed by --change.
    config = {}
    flatten("", summary["config"], config)
    changed_key = change.split("=", 1)[0] if change else None
    if not events or not events[0].new_parameters:
        errors.append("no /parameter_events message listing the parameters at start")
    else:
        first = events[0]
        if first.node != NODE:
            errors.append(f"event node {first.node!r}")
        names = [p.name for p in first.new_parameters]
        for p in first.new_parameters:
            if p.name == changed_key:
                continue
            if p.name not in config or not same(parameter_value(p), config[p.name]):
                errors.append(f"start event: {p.name} = {parameter_value(p)!r}, config has {config.get(p.name)!r}")
        for key in ("particles.count", "silo.width_m", "insert.vertex_angle_deg"):
            if key not in names:
                errors.append(f"start event lacks {key}")
        print(f"{EVENTS}: start event lists {len(names)} parameters, all equal to summary.json's config")
    if change:
        key, text = change.split("=", 1)
        value = float(text)
        hits = [e for e in events[1:] for p in e.changed_parameters if p.name == key and same(parameter_value(p), value)]
        if len(hits) != 1:
            errors.append(f"{len(hits)} /parameter_events messages change {key} to {value}")
        else:
            at = stamp_ns(hits[0].stamp)
            field = {"insert.vertex_angle_deg": "target_vertex_angle_deg",
                     "insert.height_above_orifice_m": "target_height_above_orifice_m"}[key]
            current = field.replace("target_", "")
            old = [parameter_value(p) for p in events[0].new_parameters if p.name == key][0]
            if not same(config[key], value):
                errors.append(f"summary.json's config has {key} = {config[key]}, not {value}")
            before = [m for m in ins if stamp_ns(m.header.stamp) <= at]
            after = [m for m in ins if stamp_ns(m.header.stamp) > at]
            if not before or not after:
                errors.append("the change is not inside the recorded run")
            if any(getattr(m, field) != old for m in before):
                errors.append(f"{field} is not {old} before the change")
            if any(getattr(m, field) != value for m in after):
                errors.append(f"{field} is not {value} after the change")
            if after and not after[0].moving:
                errors.append("the insert is not moving after the change")
            now = [getattr(m, current) for m in after]
            sign = 1 if value > old else -1
            if any(sign * (b - a) < 0 for a, b in zip(now, now[1:])) or (now and sign * (now[-1] - old) <= 0):
                errors.append(f"{current} does not move towards {value}: {now}")
            print(f"{key}: {old} -> {value} at {at} ns; {current} {now[:1]} .. {now[-1:]}")
    if particles:
        clouds = [m for _, m in got.get(PARTICLES, [])]
        if not clouds:
            errors.append("no particle cloud recorded")
        for m in clouds:
            if [f.name for f in m.fields] != ["x", "y", "z", "speed", "layer"] or m.point_step != 20 \
                    or len(m.data) != m.width * 20 or m.width > summary["initial_particles"] or m.width == 0:
                errors.append(f"bad particle cloud: width {m.width}, {len(m.data)} bytes")
                break
    for topic in sorted(got):
        print(f"{topic}: {len(got[topic])} messages decoded")
    return errors


def check_truncated(path, initial, interval):
    errors = []
    got, stopped = read_all(path, errors, streaming=True)
    chunks = 0
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                chunks += type(record).__name__ == "Chunk"
        except Exception:
            pass
    counts = {t: len(v) for t, v in got.items()}
    print(f"{path}: {chunks} complete chunks; reading stopped at: {stopped}")
    print("COUNTS " + json.dumps(counts, sort_keys=True))
    if chunks < 2 or not got.get(WALL):
        errors.append("no complete message chunk survived")
    check_monotonic(got, errors)
    check_counts(got, initial, errors)
    telemetry = [[header_time(t, m) for _, m in got.get(t, [])] for t in (WALL, DISCHARGE, INSERT, CLOCK)]
    n = min(len(s) for s in telemetry)
    if max(len(s) for s in telemetry) - n > 1:
        errors.append(f"telemetry topics differ by more than one interval: {counts}")
    for i in range(n):
        if len({s[i] for s in telemetry}) != 1:
            errors.append(f"message {i}: the telemetry topics have different stamps")
            break
    stamps = telemetry[0]
    for a, b in zip(stamps, stamps[1:]):
        if abs((b - a) * 1e-9 - interval) > 1e-3 * interval:
            errors.append(f"stamps {a} and {b} are not one output interval ({interval} s) apart")
            break
    events = [m for _, m in got.get(EVENTS, [])]
    if not events or not events[0].new_parameters:
        errors.append("the start /parameter_events message is missing")
    return errors


def main(argv):
    args = argv[1:]
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2

    def option(name, default=None):
        return args[args.index(name) + 1] if name in args else default

    try:
        if "--truncated" in args:
            errors = check_truncated(args[0], int(option("--initial")), float(option("--interval")))
        else:
            errors = check_complete(args[0], args[1], option("--change"), "--particles" in args)
    except Exception as exc:  # a reader refusing the file is a failure, not a crash
        import traceback
        traceback.print_exc()
        errors = [f"{type(exc).__name__}: {exc}"]
    return report(errors)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
