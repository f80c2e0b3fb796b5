#!/usr/bin/env python3
"""Independent DDS peer (Cyclone DDS) that drives a paused silo_dem node through the
co-simulation services and writes what the node published, for tests/mpi_node.rs to compare
a node over MPI ranks with one process.

    python mpi_node_peer.py --domain D --out FILE.json [--node /silo_dem]
        [--steps-before N] [--height H] [--steps-after M] [--steps-after-reset K]

StepSimulation N steps, set insert.height_above_orifice_m = H live, StepSimulation M steps,
read /diagnostics of that state; with K, ResetSimulation and StepSimulation K steps (the
insert moves to the live height from the start fill's); then set discharge.recirculate =
true (the answer and the value after it are written, whatever they are). Every
wall_pressure, discharge_rate and insert sample and the /clock after each step call go to
FILE.json, reals as Python writes them (repr: they read back bitwise).

    python mpi_node_peer.py --lifecycle --domain D --out FILE.json [--steps-before N]
        [--height H] [--steps-after M] [--steps-after-reset K]

A managed node (`--lifecycle`), as a lifecycle manager drives it: configure, activate,
StepSimulation N, deactivate, activate, StepSimulation N, deactivate, cleanup, set
insert.height_above_orifice_m = H while unconfigured, configure, activate, StepSimulation M,
shutdown. FILE.json holds the lifecycle state get_state reports after each transition, the
change_state answers, and per phase (the stepping between two deactivations) the samples,
the /clock after each step call and the /diagnostics of its last state.
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros_peer_test import (  # noqa: E402  (the shared mirrors and plumbing)
    EMPTY, Client, Clock, ClockTracker, DischargeRate, GetParameters, GetSimulationState,
    InsertState, Parameter, ResetSimulation, SetParameters, StepSimulation, WallPressure, ns, pv,
    RESULT_OK,
)
from qos_diag_peer_test import BEST_EFFORT, DiagnosticArray  # noqa: E402
from lifecycle_peer_test import ChangeState, GetState, Transition  # noqa: E402

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

# Every sample of a co-simulation kept (the node publishes a few per step call).
ALL = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile,
          Policy.History.KeepLast(10000))


def plain(sample):
    """A sample as JSON-able data (dataclasses to dicts)."""
    if hasattr(sample, "__dataclass_fields__"):
        return {k: plain(getattr(sample, k)) for k in sample.__dataclass_fields__}
    if isinstance(sample, (list, tuple)):
        return [plain(v) for v in sample]
    return sample


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", default="/silo_dem")
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--steps-before", type=int, default=400)
    ap.add_argument("--height", type=float, default=0.08)
    ap.add_argument("--steps-after", type=int, default=400)
    ap.add_argument("--steps-after-reset", type=int, default=0)
    ap.add_argument("--ready-timeout", type=float, default=240.0)
    ap.add_argument("--settle-timeout", type=float, default=120.0)
    ap.add_argument("--lifecycle", action="store_true")
    args = ap.parse_args()
    node = args.node
    dp = DomainParticipant(args.domain)
    readers = {
        "wall_pressure": DataReader(dp, Topic(dp, f"rt{node}/wall_pressure", WallPressure), qos=ALL),
        "discharge_rate": DataReader(dp, Topic(dp, f"rt{node}/discharge_rate", DischargeRate), qos=ALL),
        "insert": DataReader(dp, Topic(dp, f"rt{node}/insert", InsertState), qos=ALL),
    }
    diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray), qos=BEST_EFFORT)
    clock = ClockTracker(DataReader(dp, Topic(dp, "rt/clock", Clock), qos=ALL))
    step = Client(dp, node, "step_simulation", StepSimulation)
    state = Client(dp, node, "get_simulation_state", GetSimulationState)
    params = Client(dp, node, "set_parameters", SetParameters)
    get = Client(dp, node, "get_parameters", GetParameters)
    reset = Client(dp, node, "reset_simulation", ResetSimulation)
    got = {k: [] for k in readers}

    stamps = {k: set() for k in readers}

    def drain():
        # Not the sample at t = 0, which the node may publish before this peer is matched.
        for name, r in readers.items():
            taken = [s for s in r.take(10000) if ns(s.header.stamp) > 0]
            got[name] += [plain(s) for s in taken]
            stamps[name].update(ns(s.header.stamp) for s in taken)

    if args.lifecycle:
        state = Client(dp, node, "get_state", GetState)
    # The node answers once it is up; a step asked during the fill runs after it.
    deadline = time.time() + args.ready_timeout
    while True:
        try:
            state.call(timeout_s=2.0, **{k: 0 for k in EMPTY})
            break
        except TimeoutError:
            if time.time() > deadline:
                sys.exit("the node does not answer get_simulation_state")
    out = {"clocks": []}

    def step_and_settle(n):
        r = step.call(timeout_s=600.0, steps=n).result
        if r.result != RESULT_OK:
            sys.exit(f"StepSimulation({n}): {r.result} {r.error_message}")
        # The last step's /clock and samples arrive with the reply or after it, later on a
        # loaded machine: wait until every topic has the sample stamped at the settled clock.
        deadline = time.time() + args.settle_timeout
        while True:
            c = clock.settled(quiet_s=1.0, max_s=10.0)
            drain()
            t = ns(c.clock) if c else None
            if t is not None and all(t in stamps[name] for name in readers):
                break
            if time.time() > deadline:
                sys.exit(f"StepSimulation({n}): no sample of every topic at /clock {t} ns "
                         f"after {args.settle_timeout} s")
            time.sleep(0.2)
        out["clocks"].append(t)

    def set1(name, value):
        r = params.call(timeout_s=60.0, parameters=[Parameter(name=name, value=pv(value))]).results[0]
        return {"successful": r.successful, "reason": r.reason}

    def bed_state():
        """The bed's state of the last step, as /diagnostics (once per wall second) says it.
        Paused, the node's /diagnostics repeat one state: taken once two messages after the
        step's reply agree (a message in flight from before may not)."""
        keys = ("particles in the silo", "contacts per particle", "kinetic energy (J)",
                "steps since start")
        diagnostics.take(1000)
        seen = []
        deadline = time.time() + args.settle_timeout
        while time.time() < deadline and not (len(seen) >= 2 and seen[-1] == seen[-2]):
            for message in diagnostics.take(1000):
                seen.append({kv.key: kv.value for st in message.status for kv in st.values
                             if kv.key in keys})
            time.sleep(0.2)
        return seen[-1] if seen else None

    if args.lifecycle:
        walk_lifecycle(args, Client(dp, node, "change_state", ChangeState), state, set1,
                       step_and_settle, bed_state, got, stamps, out)
        with open(args.out, "w") as f:
            json.dump(out, f, indent=1)
        print(f"states {out['states']}, clocks {[p['clocks'] for p in out['phases']]}")
        return

    step_and_settle(args.steps_before)
    out["set_height"] = set1("insert.height_above_orifice_m", args.height)
    step_and_settle(args.steps_after)
    seen = bed_state()
    if seen:
        out["diagnostics"] = seen
    if args.steps_after_reset > 0:
        r = reset.call(timeout_s=300.0, scope=0).result
        if r.result != RESULT_OK:
            sys.exit(f"ResetSimulation: {r.result} {r.error_message}")
        step_and_settle(args.steps_after_reset)
    out["set_recirculate"] = set1("discharge.recirculate", True)
    value = get.call(timeout_s=60.0, names=["discharge.recirculate"]).values[0]
    out["recirculate_after"] = value.bool_value
    out.update(got)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
    print(f"{sum(len(v) for v in got.values())} samples, clocks {out['clocks']}")


# lifecycle_msgs/msg/Transition ids.
CONFIGURE, CLEANUP, ACTIVATE, DEACTIVATE, ACTIVE_SHUTDOWN = 1, 2, 3, 4, 7


def walk_lifecycle(args, change_state, get_state, set1, step_and_settle, bed_state, got,
                   stamps, out):
    """The managed node's walk (see the module's docstring); what it saw goes into `out`."""
    out["states"] = [get_state.call(timeout_s=10.0, **{k: 0 for k in EMPTY}).current_state.id]
    out["answers"] = []
    out["phases"] = []

    def change(transition, timeout_s=30.0):
        ok = change_state.call(timeout_s=timeout_s, transition=Transition(id=transition, label="")).success
        out["answers"].append(ok)
        out["states"].append(get_state.call(timeout_s=10.0, **{k: 0 for k in EMPTY}).current_state.id)
        if not ok:
            sys.exit(f"change_state {transition} refused; states so far {out['states']}")

    def phase(*steps):
        """Step calls while active, then what they published (from this phase only: after a
        configure the stamps start again at t = 0)."""
        for k in got:
            got[k].clear()
            stamps[k].clear()
        out["clocks"] = []
        for n in steps:
            step_and_settle(n)
        out["phases"].append({"clocks": out.pop("clocks"), "diagnostics": bed_state(),
                              **{k: list(v) for k, v in got.items()}})

    # The fill (cached after the first run) answers configure.
    change(CONFIGURE, timeout_s=args.ready_timeout)
    change(ACTIVATE)
    phase(args.steps_before)
    # Paused while inactive, the followers waiting; stepping resumes where it stopped.
    change(DEACTIVATE)
    change(ACTIVATE)
    phase(args.steps_before)
    change(DEACTIVATE)
    change(CLEANUP)
    # Unconfigured: the next configure fills with it, on every rank.
    out["set_height"] = set1("insert.height_above_orifice_m", args.height)
    change(CONFIGURE, timeout_s=args.ready_timeout)
    change(ACTIVATE)
    phase(args.steps_after)
    # The node ends by itself after its answer (the test checks the exit).
    out["answers"].append(change_state.call(
        timeout_s=30.0, transition=Transition(id=ACTIVE_SHUTDOWN, label="")).success)


if __name__ == "__main__":
    main()
