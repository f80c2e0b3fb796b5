#!/usr/bin/env python3
"""Independent DDS peer (Eclipse Cyclone DDS, pip `cyclonedds`) against a running silo_dem node.

It speaks plain DDS with the ROS 2 naming conventions (rt/ topics, rq/ and rr/ service topics,
`pkg::msg::dds_::Type_` type names), so it checks exactly what an rclcpp peer would see.

    python ros_peer_test.py [--node /silo_dem] [--domain 0] [--expect-locked]
    python ros_peer_test.py --check-mcap FILE [--node /silo_dem]   (a recording the node left)

Prints one line per check, a JSON line with the measured latency, and "N passed, N failed";
exits non-zero on any failure.
"""

import argparse
import json
import statistics
import sys
import subprocess
import time
import types
from dataclasses import dataclass, field

from cyclonedds.core import Listener, Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, int64, sequence, uint8, uint16, uint32, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

# ------------------------------------------------------------------ message mirrors


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class WallPressure(IdlStruct, typename="silo_dem::msg::dds_::WallPressure_"):
    header: Header
    segment_centre_m: sequence[float64]
    left_pressure_pa: sequence[float64]
    right_pressure_pa: sequence[float64]
    left_normal_force_n: sequence[float64]
    right_normal_force_n: sequence[float64]
    window_s: float64


@dataclass
class DischargeRate(IdlStruct, typename="silo_dem::msg::dds_::DischargeRate_"):
    header: Header
    particles_per_s: float64
    mass_kg_per_s: float64
    cumulative_particles: uint64
    cumulative_mass_kg: float64
    particles_in_silo: uint64


@dataclass
class InsertState(IdlStruct, typename="silo_dem::msg::dds_::InsertState_"):
    header: Header
    target_vertex_angle_deg: float64
    vertex_angle_deg: float64
    target_height_above_orifice_m: float64
    height_above_orifice_m: float64
    base_radius_m: float64
    enabled: bool
    moving: bool
    force_n: Vector3


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time


NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = range(10)


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8
    bool_value: bool = False
    integer_value: int64 = 0
    double_value: float64 = 0.0
    string_value: str = ""
    byte_array_value: sequence[uint8] = field(default_factory=list)
    bool_array_value: sequence[bool] = field(default_factory=list)
    integer_array_value: sequence[int64] = field(default_factory=list)
    double_array_value: sequence[float64] = field(default_factory=list)
    string_array_value: sequence[str] = field(default_factory=list)


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue


@dataclass
class ParameterEvent(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterEvent_"):
    stamp: Time
    node: str
    new_parameters: sequence[Parameter]
    changed_parameters: sequence[Parameter]
    deleted_parameters: sequence[Parameter]


@dataclass
class FloatingPointRange(IdlStruct, typename="rcl_interfaces::msg::dds_::FloatingPointRange_"):
    from_value: float64
    to_value: float64
    step: float64


@dataclass
class IntegerRange(IdlStruct, typename="rcl_interfaces::msg::dds_::IntegerRange_"):
    from_value: int64
    to_value: int64
    step: uint64


@dataclass
class ParameterDescriptor(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterDescriptor_"):
    name: str
    type: uint8
    description: str
    additional_constraints: str
    read_only: bool
    dynamic_typing: bool
    floating_point_range: sequence[FloatingPointRange, 1]
    integer_range: sequence[IntegerRange, 1]


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: sequence[str]
    prefixes: sequence[str]


def srv(pkg, name, req_fields, resp_fields):
    """Request/response IdlStruct pair with the rosidl DDS type names."""
    def make(suffix, fields):
        return dataclass(types.new_class(f"{name}_{suffix}", (IdlStruct,), {"typename": f"{pkg}::srv::dds_::{name}_{suffix}_"},
                               lambda ns: ns.update({"__annotations__": dict(fields)})))
    return make("Request", req_fields), make("Response", resp_fields)


RCL = "rcl_interfaces"
ListParameters = srv(RCL, "ListParameters", {"prefixes": sequence[str], "depth": uint64},
                     {"result": ListParametersResult})
GetParameters = srv(RCL, "GetParameters", {"names": sequence[str]}, {"values": sequence[ParameterValue]})
GetParameterTypes = srv(RCL, "GetParameterTypes", {"names": sequence[str]}, {"types": sequence[uint8]})
SetParameters = srv(RCL, "SetParameters", {"parameters": sequence[Parameter]},
                    {"results": sequence[SetParametersResult]})
SetParametersAtomically = srv(RCL, "SetParametersAtomically", {"parameters": sequence[Parameter]},
                              {"result": SetParametersResult})
DescribeParameters = srv(RCL, "DescribeParameters", {"names": sequence[str]},
                         {"descriptors": sequence[ParameterDescriptor]})


@dataclass
class SimResult(IdlStruct, typename="simulation_interfaces::msg::dds_::Result_"):
    result: uint8
    error_message: str


@dataclass
class SimulationState(IdlStruct, typename="simulation_interfaces::msg::dds_::SimulationState_"):
    state: uint8


@dataclass
class SimulatorFeatures(IdlStruct, typename="simulation_interfaces::msg::dds_::SimulatorFeatures_"):
    features: sequence[uint16]
    spawn_formats: sequence[str]
    custom_info: str


SIM = "simulation_interfaces"
EMPTY = {"structure_needs_at_least_one_member": uint8}
StepSimulation = srv(SIM, "StepSimulation", {"steps": uint64}, {"result": SimResult})
GetSimulationState = srv(SIM, "GetSimulationState", EMPTY, {"state": SimulationState, "result": SimResult})
SetSimulationState = srv(SIM, "SetSimulationState", {"state": SimulationState}, {"result": SimResult})
ResetSimulation = srv(SIM, "ResetSimulation", {"scope": uint8}, {"result": SimResult})
GetSimulatorFeatures = srv(SIM, "GetSimulatorFeatures", EMPTY, {"features": SimulatorFeatures})
RESULT_OK, RESULT_INCORRECT_STATE = 1, 3
STATE_STOPPED, STATE_PLAYING, STATE_PAUSED = 0, 1, 2


@dataclass
class RawBytes(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    """Same type name as GetParameters' request, arbitrary payload: to send truncated CDR."""
    data: sequence[uint8]


@dataclass
class Bogus(IdlStruct, typename="silo_dem::msg::dds_::Bogus_"):
    x: float64


# ------------------------------------------------------------------ plumbing

RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile,
               Policy.History.KeepLast(10))
EVENTS_QOS = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile,
                 Policy.History.KeepLast(1000))


class Client:
    """A service client over the Enhanced mapping with a plain payload: one request in flight."""

    def __init__(self, dp, node, service, types):
        req_t, resp_t = types
        self.req_t = req_t
        self.writer = DataWriter(dp, Topic(dp, f"rq{node}/{service}Request", req_t), qos=RELIABLE)
        self.reader = DataReader(dp, Topic(dp, f"rr{node}/{service}Reply", resp_t), qos=RELIABLE)
        self.service = service

    def call(self, timeout_s=5.0, **fields):
        self.reader.take(100)  # stale replies
        self.writer.write(self.req_t(**fields))
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            for s in self.reader.take_iter(timeout=duration(seconds=max(0.01, deadline - time.time()))):
                return s
        raise TimeoutError(f"{self.service}: no reply within {timeout_s} s")


def pv(value):
    if isinstance(value, bool):
        return ParameterValue(type=BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=DOUBLE, double_value=value)
    if isinstance(value, str):
        return ParameterValue(type=STRING, string_value=value)
    raise TypeError(value)


def ns(t):
    return t.sec * 1_000_000_000 + t.nanosec


class Checks:
    def __init__(self):
        self.passed = 0
        self.failed = 0

    def check(self, ok, what, detail=""):
        if ok:
            self.passed += 1
            print(f"ok   {what}")
        else:
            self.failed += 1
            print(f"FAIL {what} {detail}")
        return ok


def collect(reader, n, timeout_s):
    """Up to n samples with their receive wall time (ns)."""
    out = []
    deadline = time.time() + timeout_s
    while len(out) < n and time.time() < deadline:
        for s in reader.take_iter(timeout=duration(seconds=max(0.01, deadline - time.time()))):
            out.append((s, time.time_ns()))
            if len(out) >= n:
                break
    return out


class ClockTracker:
    """Keeps the newest /clock seen, so a paused (silent) clock still has a value."""

    def __init__(self, reader):
        self.reader = reader
        self.last = None

    def poll(self):
        got = self.reader.take(1000)
        if got:
            self.last = got[-1]
        return bool(got)

    def settled(self, quiet_s=0.3, max_s=3.0):
        """Newest /clock once the stream has been quiet for quiet_s (the node is paused)."""
        end = time.time() + max_s
        quiet_until = time.time() + quiet_s
        while time.time() < min(quiet_until, end):
            if self.poll():
                quiet_until = time.time() + quiet_s
            time.sleep(0.01)
        return self.last


class LatencyProbe(Listener):
    """Receive time minus the DDS source timestamp the node's writer set at publish, taken in
    Cyclone's listener thread so that it does not include this script's polling delay."""

    def __init__(self):
        super().__init__()
        self.samples_ms = []
        self.enabled = False

    def on_data_available(self, reader):
        now = time.time_ns()
        for s in reader.take(100):
            if self.enabled and s.sample_info.source_timestamp > 0:
                self.samples_ms.append((now - s.sample_info.source_timestamp) / 1e6)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", default="/silo_dem")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--expect-locked", action="store_true")
    ap.add_argument("--malformed-only", action="store_true")
    ap.add_argument("--check-mcap", metavar="FILE")
    args = ap.parse_args()
    node = args.node
    if args.malformed_only:
        return send_malformed(args)
    if args.check_mcap:
        return check_mcap(args.check_mcap, node)
    c = Checks()

    dp = DomainParticipant(args.domain)
    wall_r = DataReader(dp, Topic(dp, f"rt{node}/wall_pressure", WallPressure), qos=RELIABLE)
    rate_r = DataReader(dp, Topic(dp, f"rt{node}/discharge_rate", DischargeRate), qos=RELIABLE)
    insert_r = DataReader(dp, Topic(dp, f"rt{node}/insert", InsertState), qos=RELIABLE)
    clock_r = DataReader(dp, Topic(dp, "rt/clock", Clock), qos=RELIABLE)
    probe = LatencyProbe()
    # Kept in a variable: a collected reader stops listening.
    probe_r = DataReader(dp, Topic(dp, f"rt{node}/wall_pressure", WallPressure), qos=RELIABLE, listener=probe)
    events_r = DataReader(dp, Topic(dp, "rt/parameter_events", ParameterEvent), qos=EVENTS_QOS)
    cl = {name: Client(dp, node, name, t) for name, t in [
        ("list_parameters", ListParameters), ("get_parameters", GetParameters),
        ("get_parameter_types", GetParameterTypes), ("set_parameters", SetParameters),
        ("set_parameters_atomically", SetParametersAtomically), ("describe_parameters", DescribeParameters),
        ("step_simulation", StepSimulation), ("get_simulation_state", GetSimulationState),
        ("set_simulation_state", SetSimulationState), ("reset_simulation", ResetSimulation),
        ("get_simulator_features", GetSimulatorFeatures)]}
    time.sleep(1.0)  # discovery

    def get(*names):
        return cl["get_parameters"].call(names=list(names)).values

    def set1(name, value):
        return cl["set_parameters"].call(parameters=[Parameter(name=name, value=value)]).results[0]

    # --- topics, and latency (DDS source timestamp, set by the node at publish, vs receive)
    walls = collect(wall_r, 20, 5.0)
    c.check(len(walls) >= 5, "wall_pressure received", f"{len(walls)} samples")
    if walls:
        w = walls[-1][0]
        c.check(len(w.segment_centre_m) == len(w.left_pressure_pa) == len(w.right_normal_force_n) > 0,
                "wall_pressure arrays per segment", f"{len(w.segment_centre_m)}")
        c.check(w.header.frame_id == "silo", "wall_pressure frame_id", w.header.frame_id)
        stamps = [ns(s.header.stamp) for s, _ in walls]
        c.check(all(b > a for a, b in zip(stamps, stamps[1:])), "wall_pressure stamps increase (sim time)")
    # The first particles leave ~0.15 s of simulation time after the plug is pulled.
    rates, t_end = [], time.time() + 30.0
    while time.time() < t_end and not (len(rates) >= 3 and rates[-1][0].particles_per_s > 0):
        rates += collect(rate_r, 5, 1.0)
    c.check(len(rates) >= 3 and rates[-1][0].particles_per_s > 0, "discharge_rate received and decoded",
            f"{len(rates)} samples, last {rates[-1][0].particles_per_s if rates else None} particles/s")
    clocks = collect(clock_r, 20, 3.0)
    c.check(len(clocks) >= 3, "clock received", f"{len(clocks)}")

    # --- list / get / types / describe
    names = cl["list_parameters"].call(prefixes=[], depth=0).result.names
    for key in ["insert.vertex_angle_deg", "silo.width_m", "publish_rate_hz", "use_sim_time", "paused"]:
        c.check(key in names, f"list_parameters has {key}")
    values = get("insert.vertex_angle_deg", "silo.width_m", "time_step_s", "no.such_key")
    c.check(values[0].type == DOUBLE and values[1].type == DOUBLE and values[3].type == NOT_SET,
            "get_parameters types", str([v.type for v in values]))
    dt = values[2].double_value
    types = cl["get_parameter_types"].call(names=["insert.enabled", "particles.count", "silo.geometry"]).types
    c.check(list(types) == [BOOL, INTEGER, STRING], "get_parameter_types", str(list(types)))
    d = cl["describe_parameters"].call(
        names=["insert.vertex_angle_deg", "silo.width_m", "silo.geometry", "particles.count"]).descriptors
    c.check(d[0].description != "" and d[0].floating_point_range
            and d[0].floating_point_range[0].from_value == 10.0 and d[0].floating_point_range[0].to_value == 170.0,
            "describe: real description and floating_point_range", str(d[0]))
    c.check(d[0].read_only == args.expect_locked, "describe: live key read_only only when locked")
    c.check(d[1].read_only, "describe: silo.width_m read_only")
    c.check("planar" in d[2].additional_constraints, "describe: enum choices in additional_constraints")
    c.check(d[3].integer_range and d[3].integer_range[0].from_value == 1, "describe: integer_range")

    if args.expect_locked:
        r = set1("publish_rate_hz", pv(10.0))
        c.check(not r.successful and "locked" in r.reason, "locked: refusal says so", r.reason)
        r = cl["set_simulation_state"].call(state=SimulationState(state=STATE_PAUSED)).result
        c.check(r.result != RESULT_OK and "locked" in r.error_message, "locked: pause refused", r.error_message)
        return finish(c)

    # --- set: valid, out-of-range, wrong type, read-only, infeasible
    events_r.take(1000)
    r = set1("insert.vertex_angle_deg", pv(90.0))
    c.check(r.successful, "set valid insert.vertex_angle_deg=90", r.reason)
    ev = collect(events_r, 1, 2.0)
    c.check(bool(ev) and any(p.name == "insert.vertex_angle_deg" and p.value.double_value == 90.0
                             for p in ev[0][0].changed_parameters) and ev[0][0].node == node,
            "/parameter_events announces the change")
    c.check(get("insert.vertex_angle_deg")[0].double_value == 90.0, "get returns the new value")
    # InsertState follows the change at bounded speed until it arrives.
    insert_r.take(1000)
    seen, arrived, t_end = [], False, time.time() + 6.0
    while time.time() < t_end and not arrived:
        for s, _ in collect(insert_r, 1, 1.0):
            seen.append(s.vertex_angle_deg)
            arrived = s.target_vertex_angle_deg == 90.0 and s.vertex_angle_deg == 90.0 and not s.moving
    c.check(arrived and len(set(seen)) > 2 and all(b >= a for a, b in zip(seen, seen[1:])),
            "InsertState follows the change monotonically until it arrives", str(seen[:3] + seen[-2:]))
    r = set1("insert.vertex_angle_deg", pv(500.0))
    c.check(not r.successful and "range" in r.reason and "170" in r.reason, "out-of-range refused", r.reason)
    r = set1("insert.vertex_angle_deg", pv("steep"))
    c.check(not r.successful and "type" in r.reason, "wrong type refused", r.reason)
    r = set1("silo.width_m", pv(0.5))
    c.check(not r.successful and "read-only" in r.reason, "read-only refused", r.reason)
    r = set1("insert.height_above_orifice_m", pv(0.0))
    c.check(not r.successful and "infeasible" in r.reason, "geometrically infeasible refused", r.reason)
    r = set1("no.such_key", pv(1.0))
    c.check(not r.successful and "not declared" in r.reason, "undeclared refused", r.reason)
    r = cl["set_parameters_atomically"].call(parameters=[
        Parameter(name="insert.vertex_angle_deg", value=pv(45.0)),
        Parameter(name="insert.base_radius_m", value=pv(99.0))]).result
    c.check(not r.successful and "insert.base_radius_m" in r.reason, "set_atomically refuses the set", r.reason)
    c.check(get("insert.vertex_angle_deg")[0].double_value == 90.0, "set_atomically is all-or-nothing")
    r = cl["set_parameters_atomically"].call(parameters=[
        Parameter(name="insert.vertex_angle_deg", value=pv(60.0)),
        Parameter(name="publish_rate_hz", value=pv(1000.0))]).result
    c.check(r.successful and get("publish_rate_hz")[0].double_value == 1000.0, "set_atomically valid set", r.reason)
    # Publish latency, 3 s: 1000 Hz of simulation time is some 50 Hz of wall time for the small
    # test silo (the real solver runs at a few percent of real time).
    probe.enabled = True
    time.sleep(3.0)
    probe.enabled = False
    lat = sorted(probe.samples_ms)
    if lat:
        print(json.dumps({"latency_ms": {"n": len(lat), "wall_rate_hz": round(len(lat) / 3.0, 1),
                                         "median": round(statistics.median(lat), 3),
                                         "p95": round(lat[int(0.95 * (len(lat) - 1))], 3),
                                         "max": round(lat[-1], 3)}}))
    c.check(len(lat) >= 30 and probe_r is not None, "publish latency measured", f"{len(lat)} samples")
    clock = ClockTracker(clock_r)

    # --- co-simulation: features, pause, step by N time steps and by a duration, resume, reset
    f = cl["get_simulator_features"].call(structure_needs_at_least_one_member=0).features
    c.check(31 in f.features and 32 in f.features and 24 in f.features, "simulator features", str(f.features))
    r = cl["step_simulation"].call(steps=10).result
    c.check(r.result == RESULT_INCORRECT_STATE, "step refused while playing", r.error_message)
    r = cl["set_simulation_state"].call(state=SimulationState(state=STATE_PAUSED)).result
    c.check(r.result == RESULT_OK, "pause", r.error_message)
    st = cl["get_simulation_state"].call(structure_needs_at_least_one_member=0)
    c.check(st.state.state == STATE_PAUSED, "state is paused", str(st.state.state))
    c.check(get("paused")[0].bool_value, "paused parameter follows the state")
    for steps in [1000, round(0.0123 / dt)]:
        before = clock.settled()
        r = cl["step_simulation"].call(steps=steps, timeout_s=20.0).result
        after = clock.settled()
        ok = r.result == RESULT_OK and before is not None and after is not None
        delta = ns(after.clock) - ns(before.clock) if ok else None
        expect = round(steps * dt * 1e9)
        c.check(ok and abs(delta - expect) <= 1,
                f"step {steps} steps ({steps * dt:.6f} s): clock advanced by exactly that",
                f"delta={delta} ns expected={expect} ns")
    # --- malformed requests must not take the node down. Another process: one Cyclone domain
    # per process cannot hold two types under one topic name.
    bad = subprocess.run([sys.executable, __file__, "--malformed-only", "--node", node,
                          "--domain", str(args.domain)], timeout=30)
    c.check(bad.returncode == 0, "malformed requests sent")
    try:
        v = get("insert.vertex_angle_deg")
        c.check(v[0].double_value == 60.0, "node still answers after malformed requests")
    except TimeoutError as e:
        c.check(False, "node still answers after malformed requests", str(e))
    r = cl["set_simulation_state"].call(state=SimulationState(state=STATE_PLAYING)).result
    c.check(r.result == RESULT_OK, "resume", r.error_message)
    a = clock.settled()
    time.sleep(0.5)
    clock.poll()
    c.check(a is not None and clock.last is not None and ns(clock.last.clock) > ns(a.clock),
            "clock runs again after resume")
    r = cl["reset_simulation"].call(scope=0).result
    c.check(r.result == RESULT_OK, "reset", r.error_message)
    got = collect(clock_r, 3, 2.0)
    c.check(bool(got) and min(ns(s.clock) for s, _ in got) < 200_000_000, "clock back near zero after reset")
    return finish(c)


def send_malformed(args):
    node = args.node
    dp = DomainParticipant(args.domain)
    raw_w = DataWriter(dp, Topic(dp, f"rq{node}/get_parametersRequest", RawBytes), qos=RELIABLE)
    bogus_w = DataWriter(dp, Topic(dp, f"rq{node}/set_parametersRequest", Bogus), qos=RELIABLE)
    time.sleep(1.0)
    # Claims 6 names, then a string of length 0xfffffff0: truncated CDR.
    raw_w.write(RawBytes(data=[0xF0, 0xFF, 0xFF, 0xFF, 0x61, 0x62]))
    raw_w.write(RawBytes(data=[]))
    # Wrong type on a request topic.
    bogus_w.write(Bogus(x=1.0))
    time.sleep(0.5)
    return 0


def check_mcap(path, node):
    """The recording a node stopped by SIGINT left: summary, statistics, the node's topics."""
    from mcap.reader import make_reader
    c = Checks()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        c.check(summary is not None and summary.statistics is not None, "recording has a summary")
        if summary is None or summary.statistics is None:
            return finish(c)
        topics = {ch.topic for ch in summary.channels.values()}
        for t in [f"{node}/wall_pressure", f"{node}/discharge_rate", f"{node}/insert", "/clock",
                  "/parameter_events"]:
            c.check(t in topics, f"recording has {t}", str(sorted(topics)))
        counts = summary.statistics.channel_message_counts
        by_topic = {summary.channels[k].topic: v for k, v in counts.items()}
        c.check(by_topic.get(f"{node}/wall_pressure", 0) > 0 and by_topic.get("/clock", 0) > 0,
                "recording has wall_pressure and /clock messages", str(by_topic))
        c.check(by_topic.get("/parameter_events", 0) >= 1, "recording has the start-up parameter event")
        n = sum(1 for _ in reader.iter_messages(topics=[f"{node}/wall_pressure"]))
        c.check(n == by_topic.get(f"{node}/wall_pressure"), "every wall_pressure message reads back", f"{n}")
    return finish(c)


def finish(c):
    print(f"{c.passed} passed, {c.failed} failed")
    return 0 if c.failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
