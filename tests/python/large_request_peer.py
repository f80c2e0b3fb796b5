#!/usr/bin/env python3
"""Large parameter requests against a running silo_dem node (Cyclone DDS peer).

    python large_request_peer.py [--node /silo_dem] [--domain 0]

set_parameters with 1,000 and 10,000 entries and set_parameters_atomically with 10,000 are
refused whole with the reason; a name given twice is refused; every declared parameter at once
is answered entry by entry; a get sent while a 10,000-entry set is in flight is answered.
Prints one line per check, a JSON line with the measured times, and "N passed, N failed".
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros_peer_test import (Checks, Client, DomainParticipant, GetParameters, ListParameters,  # noqa: E402
                           Parameter, SetParameters, SetParametersAtomically, finish, pv)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", default="/silo_dem")
    ap.add_argument("--domain", type=int, default=0)
    args = ap.parse_args()
    c = Checks()
    dp = DomainParticipant(args.domain)
    cl = {name: Client(dp, args.node, name, t) for name, t in [
        ("list_parameters", ListParameters), ("get_parameters", GetParameters),
        ("set_parameters", SetParameters), ("set_parameters_atomically", SetParametersAtomically)]}
    time.sleep(1.5)  # discovery
    times = {}

    names = list(cl["list_parameters"].call(prefixes=[], depth=0).result.names)
    declared = len(names)
    c.check(declared > 50, "list_parameters", f"{declared} names")

    def timed(key, client, timeout_s, **fields):
        t0 = time.time()
        reply = cl[client].call(timeout_s=timeout_s, **fields)
        times[key] = round(time.time() - t0, 3)
        return reply

    for n in (1_000, 10_000):
        params = [Parameter(name=f"no.such_{i}", value=pv(1.0)) for i in range(n)]
        try:
            r = timed(f"set_{n}_s", "set_parameters", 60.0, parameters=params).results
            c.check(len(r) == n and not any(x.successful for x in r)
                    and f"{n} entries, more than the {declared} declared parameters" in r[0].reason,
                    f"set_parameters with {n} entries refused whole", r[0].reason if r else "no results")
        except TimeoutError as e:
            c.check(False, f"set_parameters with {n} entries answered", str(e))
    params = [Parameter(name=f"no.such_{i}", value=pv(1.0)) for i in range(10_000)]
    try:
        r = timed("set_atomically_10000_s", "set_parameters_atomically", 60.0, parameters=params).result
        c.check(not r.successful and "10000 entries" in r.reason,
                "set_parameters_atomically with 10,000 entries refused", r.reason)
    except TimeoutError as e:
        c.check(False, "set_parameters_atomically with 10,000 entries answered", str(e))

    twice = [Parameter(name="publish_rate_hz", value=pv(50.0)), Parameter(name="publish_rate_hz", value=pv(60.0))]
    r = cl["set_parameters"].call(parameters=twice).results
    c.check(len(r) == 2 and not r[0].successful and "named twice" in r[0].reason,
            "a name given twice is refused", r[0].reason if r else "")

    # Every declared parameter once, at its current value: answered entry by entry.
    values = cl["get_parameters"].call(names=names).values
    every = [Parameter(name=n, value=v) for n, v in zip(names, values)]
    r = timed(f"set_all_{declared}_s", "set_parameters", 60.0, parameters=every).results
    live_ok = [n for n, x in zip(names, r) if x.successful]
    c.check(len(r) == declared and "insert.vertex_angle_deg" in live_ok and "silo.width_m" not in live_ok,
            f"every declared parameter at once ({declared}) answered entry by entry",
            f"{len(r)} results, {len(live_ok)} accepted")

    # A get while a 10,000-entry set is in flight (no waiting for the set's reply first).
    cl["set_parameters"].reader.take(100)
    t0 = time.time()
    cl["set_parameters"].writer.write(SetParameters[0](parameters=params))
    try:
        v = cl["get_parameters"].call(timeout_s=30.0, names=["insert.vertex_angle_deg"]).values
        times["get_during_set_10000_s"] = round(time.time() - t0, 3)
        c.check(len(v) == 1 and v[0].double_value > 0, "a get during a 10,000-entry set is answered",
                f"{times['get_during_set_10000_s']} s")
    except TimeoutError as e:
        c.check(False, "a get during a 10,000-entry set is answered", str(e))
    print(json.dumps({"large_requests_s": times, "declared": declared}))
    return finish(c)


if __name__ == "__main__":
    sys.exit(main())
