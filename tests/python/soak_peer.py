#!/usr/bin/env python3
"""Soak peer (Cyclone DDS) for tests/soak.sh: for N minutes, one parameter change a second
against a running silo_dem node, every /clock sample checked for going backwards.

    python soak_peer.py --minutes N [--node /silo_dem] [--domain 0]

Prints one JSON line at the end (sets sent/answered/successful, set latency, /clock samples,
backward steps, the simulated time covered); exits non-zero if a set went unanswered, was
refused, or /clock went backwards.
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros_peer_test import (Client, Clock, DataReader, DomainParticipant, GetParameters, Parameter,  # noqa: E402
                           RELIABLE, SetParameters, Topic, ns, pv)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, required=True)
    ap.add_argument("--node", default="/silo_dem")
    ap.add_argument("--domain", type=int, default=0)
    args = ap.parse_args()
    dp = DomainParticipant(args.domain)
    clock_r = DataReader(dp, Topic(dp, "rt/clock", Clock), qos=RELIABLE)
    set_c = Client(dp, args.node, "set_parameters", SetParameters)
    get_c = Client(dp, args.node, "get_parameters", GetParameters)
    time.sleep(2.0)  # discovery

    sent = answered = successful = mismatched = 0
    latencies = []
    clock_n = backwards = 0
    first_clock = last_clock = None
    failures = []

    def drain_clock():
        nonlocal clock_n, backwards, first_clock, last_clock
        for s in clock_r.take(10000):
            t = ns(s.clock)
            clock_n += 1
            if last_clock is not None and t < last_clock:
                backwards += 1
                failures.append(f"/clock back from {last_clock} to {t} ns")
            if first_clock is None:
                first_clock = t
            last_clock = t if last_clock is None else max(last_clock, t)

    angles = [60.0, 75.0, 90.0, 75.0]
    end = time.time() + args.minutes * 60.0
    next_at = time.time()
    while time.time() < end:
        drain_clock()
        angle = angles[sent % len(angles)]
        sent += 1
        t0 = time.time()
        try:
            r = set_c.call(parameters=[Parameter(name="insert.vertex_angle_deg", value=pv(angle))]).results[0]
            latencies.append(time.time() - t0)
            answered += 1
            if r.successful:
                successful += 1
                v = get_c.call(names=["insert.vertex_angle_deg"]).values[0].double_value
                if v != angle:
                    mismatched += 1
                    failures.append(f"get after set {angle}: {v}")
            else:
                failures.append(f"set {angle} refused: {r.reason}")
        except TimeoutError as e:
            failures.append(str(e))
        next_at += 1.0
        time.sleep(max(0.0, next_at - time.time()))
    drain_clock()
    latencies.sort()
    summary = {
        "minutes": args.minutes, "sets_sent": sent, "sets_answered": answered, "sets_successful": successful,
        "get_mismatches": mismatched,
        "set_latency_ms": {"median": round(1e3 * latencies[len(latencies) // 2], 2) if latencies else None,
                           "p99": round(1e3 * latencies[int(0.99 * (len(latencies) - 1))], 2) if latencies else None,
                           "max": round(1e3 * latencies[-1], 2) if latencies else None},
        "clock_samples": clock_n, "clock_backwards": backwards,
        "sim_time_s": round((last_clock - first_clock) / 1e9, 3) if clock_n else 0.0,
        "failures": failures[:20],
    }
    print(json.dumps(summary))
    ok = sent > 0 and answered == sent and successful == sent and mismatched == 0 and backwards == 0 and clock_n > 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
