#!/usr/bin/env python3
"""LAMMPS reference run of silo-dem's paper silo (issue #20): the initial fill, the run, and
the reduction of LAMMPS' and silo-dem's outputs to the same statistics.

  reference.py fill SEED COUNT DATA  write the unsettled fill as a LAMMPS data file
  reference.py reduce-lammps DIR     DIR/flow.txt + DIR/hopper.txt -> DIR/result.json
  reference.py reduce-silo-dem DIR   DIR/timeseries.csv + summary.json -> DIR/result.json
  reference.py table RESULT.json...  markdown comparison of the results (mean ± SE)
  reference.py compare RESULT.json... the same as JSON: per quantity each code's mean and SE,
                                      and the difference in SE (z) when there are two codes

Standard library only. Both codes are reduced by the same estimator (docs/study-statistics.md):
the window is 15-60 % of the initial mass discharged; the rate and every hopper segment's
pressure get a standard error from 4 equal batches of that window.
"""
import json
import math
import os
import sys

# The paper preset (silo-dem `Config::paper()`, `silo-dem config`): silo, insert, particles.
WIDTH, HEIGHT, HOPPER_ANGLE_DEG, OUTLET = 0.4, 0.7, 30.0, 0.08
INSERT_ANGLE_DEG, INSERT_BASE_HALF, INSERT_HEIGHT = 60.0, 0.04, 0.06
DIAMETERS, DENSITY = (0.006, 0.0075), 1033.0
SEGMENTS = 10
SLAB_DEPTH = max(DIAMETERS)  # silo.depth_m = 0: one largest diameter
HOPPER_HEIGHT = 0.5 * (WIDTH - OUTLET) * math.tan(math.radians(HOPPER_ANGLE_DEG))
HOPPER_LENGTH = 0.5 * (WIDTH - OUTLET) / math.cos(math.radians(HOPPER_ANGLE_DEG))
MASK = (1 << 64) - 1


def insert_vertices():
    """Counter-clockwise (x, z): base corners and apex (silo-dem `InsertShape::vertices`)."""
    c = INSERT_BASE_HALF / math.tan(math.radians(0.5 * INSERT_ANGLE_DEG))
    r, h = INSERT_BASE_HALF, INSERT_HEIGHT
    return [(-r, h), (r, h), (0.0, h + c)]


class SplitMix64:
    """silo-dem's `next_random` (src/scenario/silo/mod.rs), bit for bit."""

    def __init__(self, state):
        self.state = state & MASK

    def next(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        z ^= z >> 31
        return (z >> 11) / float(1 << 53)


def side_clearance(x, z):
    a = math.radians(HOPPER_ANGLE_DEG)
    wall = 0.5 * WIDTH - abs(x)
    hopper = (abs(x) - 0.5 * OUTLET) * -math.sin(a) + z * math.cos(a)
    return min(wall, hopper)


def insert_distance(x, z):
    """Distance from the insert triangle (negative or zero inside)."""
    v = insert_vertices()
    best, outside = None, False
    for k in range(3):
        (ax, az), (bx, bz) = v[k], v[(k + 1) % 3]
        ex, ez = bx - ax, bz - az
        length = math.hypot(ex, ez)
        nx, nz = ez / length, -ex / length  # outward for counter-clockwise vertices
        if (x - ax) * nx + (z - az) * nz > 0.0:
            outside = True
            t = max(0.0, min(1.0, ((x - ax) * ex + (z - az) * ez) / (length * length)))
            d = math.hypot(x - ax - t * ex, z - az - t * ez)
            best = d if best is None else min(best, d)
    return best if outside else -1.0


def lattice_fill(seed, count):
    """silo-dem's planar `lattice_fill`: the same sites, jitter, velocities and size shuffle."""
    largest = max(DIAMETERS)
    jitter = 0.02 * largest
    spacing = largest * 1.01 + 2.0 * math.sqrt(2.0) * jitter
    row_height = spacing * math.sqrt(3.0) / 2.0
    rng = SplitMix64(((seed * 0x2545F4914F6CDD1D) & MASK) ^ 0xF111)
    room = 0.5 * largest + jitter
    sites, row = [], 0
    while len(sites) < count:
        z = 0.5 * largest + jitter + row * row_height
        if z + 0.5 * largest > HEIGHT:
            sys.exit(f"{count} particles do not fit below the silo top")
        half = 0.5 * WIDTH
        offset = 0.0 if row % 2 == 0 else 0.5 * spacing
        x = -(math.floor(half / spacing) * spacing) + offset
        while x <= half and len(sites) < count:
            if side_clearance(x, z) > room and insert_distance(x, z) > room:
                sites.append((x, z))
            x += spacing
        row += 1
    particles = []
    for k, (x, z) in enumerate(sites):
        diameter = DIAMETERS[k % len(DIAMETERS)]
        rng.next()
        dx = (rng.next() - 0.5) * 2.0 * jitter
        dz = (rng.next() - 0.5) * 2.0 * jitter
        vx = (rng.next() - 0.5) * 0.05
        vz = (rng.next() - 0.5) * 0.05
        particles.append([x + dx, z + dz, vx, vz, diameter])
    for i in range(len(particles) - 1, 0, -1):
        j = int(rng.next() * (i + 1))
        particles[i][4], particles[j][4] = particles[j][4], particles[i][4]
    return particles


def write_fill(seed, count, path):
    particles = lattice_fill(seed, count)
    with open(path, "w") as out:
        out.write(f"silo-dem paper silo, unsettled lattice of seed {seed} (x, y) = silo (x, z)\n\n")
        out.write(f"{len(particles)} atoms\n1 atom types\n\n")
        out.write("-0.25 0.25 xlo xhi\n-0.05 0.75 ylo yhi\n-0.5 0.5 zlo zhi\n\n")
        out.write("Atoms # sphere\n\n")
        for i, (x, z, _, _, d) in enumerate(particles, 1):
            out.write(f"{i} 1 {d!r} {DENSITY!r} {x!r} {z!r} 0.0\n")
        out.write("\nVelocities\n\n")
        for i, (_, _, vx, vz, _) in enumerate(particles, 1):
            out.write(f"{i} {vx!r} {vz!r} 0.0 0.0 0.0 0.0\n")


def crossing_time(times, values, level):
    """First time the piecewise-linear series reaches `level`."""
    for k in range(1, len(times)):
        if values[k] >= level:
            v0, v1 = values[k - 1], values[k]
            f = 0.0 if v1 == v0 else (level - v0) / (v1 - v0)
            return times[k - 1] + f * (times[k] - times[k - 1])
    return None


def interpolate(times, values, t):
    for k in range(1, len(times)):
        if times[k] >= t:
            f = (t - times[k - 1]) / (times[k] - times[k - 1])
            return values[k - 1] + f * (values[k] - values[k - 1])
    return values[-1]


def mean_se(values):
    n = len(values)
    mean = sum(values) / n
    var = sum((v - mean) ** 2 for v in values) / (n - 1)
    return mean, math.sqrt(var / n)


def reduce(code, flow, rows, initial_mass, batches=4):
    """`flow`: (t, discharged particles, discharged mass) samples; `rows`: (t, left[10],
    right[10]) mean pressures per output interval. Same estimator for both codes."""
    times = [f[0] for f in flow]
    count = [f[1] for f in flow]
    mass = [f[2] for f in flow]
    t15 = crossing_time(times, mass, 0.15 * initial_mass)
    t60 = crossing_time(times, mass, 0.60 * initial_mass)
    if t15 is None or t60 is None:
        sys.exit(f"{code}: less than 60 % of the mass discharged")
    edges = [t15 + (t60 - t15) * k / batches for k in range(batches + 1)]
    n_at = [interpolate(times, count, t) for t in edges]
    block_rates = [(n_at[k + 1] - n_at[k]) / (edges[k + 1] - edges[k]) for k in range(batches)]
    rate = (n_at[-1] - n_at[0]) / (t60 - t15)
    inside = [r for r in rows if t15 < r[0] <= t60]
    size = len(inside) // batches
    if size == 0:
        sys.exit(f"{code}: fewer than {batches} output intervals in the window")
    blocks = [inside[k * size:(k + 1) * size] for k in range(batches)]

    def segment_stats(side):
        out = []
        for s in range(SEGMENTS):
            means = [sum(r[side][s] for r in b) / len(b) for b in blocks]
            m, se = mean_se(means)
            out.append({"mean": m, "se": se})
        return out

    wall_means = [sum(sum(r[1]) + sum(r[2]) for r in b) / (2 * SEGMENTS * len(b)) for b in blocks]
    wall_mean, wall_se = mean_se(wall_means)
    _, rate_se = mean_se(block_rates)
    return {
        "code": code,
        "window_s": [t15, t60],
        "discharge_rate_particles_per_s": {"mean": rate, "se": rate_se},
        "batch_rates_particles_per_s": block_rates,
        "segment_pressure_pa": {"left": segment_stats(1), "right": segment_stats(2)},
        "hopper_mean_pressure_pa": {"mean": wall_mean, "se": wall_se},
        "rows_in_window": len(inside),
    }


def reduce_lammps(directory):
    meta = json.load(open(os.path.join(directory, "meta.json")))
    flow = []
    for line in open(os.path.join(directory, "flow.txt")):
        if line.startswith("#") or not line.strip():
            continue
        t, n, m = (float(v) for v in line.split()[:3])
        flow.append((t, meta["initial_particles"] - n, meta["initial_mass_kg"] - m))
    area = HOPPER_LENGTH / SEGMENTS * SLAB_DEPTH
    rows = []
    for line in open(os.path.join(directory, "hopper.txt")):
        if line.startswith("#") or not line.strip():
            continue
        values = [float(v) for v in line.split()]
        # fix ave/time stamps the step at the end of the interval; the discharge starts at
        # step `discharge_step`.
        t = (values[0] - meta["discharge_step"]) * meta["time_step_s"]
        forces = values[1:]
        left = [f / area for f in forces[:SEGMENTS]]
        right = [f / area for f in forces[SEGMENTS:2 * SEGMENTS]]
        rows.append((t, left, right))
    result = reduce(f"LAMMPS seed {meta['seed']}", flow, rows, meta["initial_mass_kg"])
    result.update({k: meta[k] for k in ("seed", "initial_particles", "initial_mass_kg", "settle_s")})
    version = os.path.join(directory, "lammps_version.txt")
    result["lammps_version"] = open(version).read().strip() if os.path.exists(version) else "unknown"
    return result


def reduce_silo_dem(directory):
    summary = json.load(open(os.path.join(directory, "summary.json")))
    lines = open(os.path.join(directory, "timeseries.csv")).read().split("\n")
    header = lines[0].split(",")
    col = {name: k for k, name in enumerate(header)}
    flow, rows = [(0.0, 0, 0.0)], []
    for line in lines[1:]:
        if not line.strip():
            continue
        v = [float(x) for x in line.split(",")]
        flow.append((v[col["time_s"]], v[col["discharged_particles"]], v[col["discharged_mass_kg"]]))
        left = [v[col[f"left_s{k}_pa"]] for k in range(1, SEGMENTS + 1)]
        right = [v[col[f"right_s{k}_pa"]] for k in range(1, SEGMENTS + 1)]
        rows.append((v[col["time_s"]], left, right))
    result = reduce(f"silo-dem seed {summary['config']['seed']}", flow, rows, summary["initial_mass_kg"])
    result.update({
        "seed": summary["config"]["seed"],
        "initial_particles": summary["initial_particles"],
        "initial_mass_kg": summary["initial_mass_kg"],
        # silo-dem's own figures, from its exact discharge history: a check of the estimator.
        "summary_discharge_rate_particles_per_s": summary["discharge_rate_particles_per_s"],
        "summary_rate_window_s": summary["rate_window_s"],
    })
    return result


def combine(results):
    """Mean over seeds; SE = sd(seed means)/√N, never below the within-run part √ΣSE²/N."""
    n = len(results)

    def pooled(pick):
        means = [pick(r)["mean"] for r in results]
        within = math.sqrt(sum(pick(r)["se"] ** 2 for r in results)) / n
        mean = sum(means) / n
        if n < 2:
            return mean, within
        return mean, max(mean_se(means)[1], within)

    out = {"rate": pooled(lambda r: r["discharge_rate_particles_per_s"]),
           "wall": pooled(lambda r: r["hopper_mean_pressure_pa"])}
    for s in range(SEGMENTS):
        # Both walls of segment s+1: the silo is symmetric, so their mean is the segment's.
        out[f"s{s + 1}"] = pooled(lambda r, s=s: {
            "mean": 0.5 * (r["segment_pressure_pa"]["left"][s]["mean"] + r["segment_pressure_pa"]["right"][s]["mean"]),
            "se": 0.5 * math.hypot(r["segment_pressure_pa"]["left"][s]["se"], r["segment_pressure_pa"]["right"][s]["se"]),
        })
    return out


LABELS = [("rate", "discharge rate (particles/s)"), ("wall", "hopper mean pressure (Pa)")] + [
    (f"s{s}", f"hopper segment s{s} (Pa, both walls)") for s in range(1, SEGMENTS + 1)]


def grouped(paths):
    groups = {}
    for p in paths:
        r = json.load(open(p))
        groups.setdefault(r["code"].split()[0], []).append(r)
    names = sorted(groups)
    return groups, names, {name: combine(groups[name]) for name in names}


def compare(paths):
    groups, names, combined = grouped(paths)
    out = {"seeds": {n: [r["seed"] for r in groups[n]] for n in names}}
    for key, _ in LABELS:
        entry = {n: list(combined[n][key]) for n in names}
        if len(names) == 2:
            (a, sa), (b, sb) = combined[names[0]][key], combined[names[1]][key]
            entry["z"] = (a - b) / math.hypot(sa, sb)
            entry["relative"] = (a - b) / b
        out[key] = entry
    print(json.dumps(out, indent=1))


def table(paths):
    groups, names, combined = grouped(paths)
    head = "| quantity | " + " | ".join(f"{n} ({len(groups[n])} seed{'s' * (len(groups[n]) > 1)})" for n in names)
    lines = [head + " | difference (SE) |" if len(names) == 2 else head + " |",
             "|---" * (len(names) + 1 + (len(names) == 2)) + "|"]
    for key, label in LABELS:
        cells = [f"{combined[n][key][0]:.1f} ± {combined[n][key][1]:.1f}" for n in names]
        row = f"| {label} | " + " | ".join(cells)
        if len(names) == 2:
            (a, sa), (b, sb) = combined[names[0]][key], combined[names[1]][key]
            se = math.hypot(sa, sb)
            row += f" | {100 * (a - b) / b:+.1f} % ({(a - b) / se:+.1f} SE)"
        lines.append(row + " |")
    print("\n".join(lines))


def main():
    command = sys.argv[1] if len(sys.argv) > 1 else ""
    if command == "fill" and len(sys.argv) == 5:
        write_fill(int(sys.argv[2]), int(sys.argv[3]), sys.argv[4])
    elif command in ("reduce-lammps", "reduce-silo-dem") and len(sys.argv) == 3:
        directory = sys.argv[2]
        result = reduce_lammps(directory) if command == "reduce-lammps" else reduce_silo_dem(directory)
        with open(os.path.join(directory, "result.json"), "w") as out:
            json.dump(result, out, indent=1)
        print(json.dumps({k: result[k] for k in ("code", "window_s", "discharge_rate_particles_per_s", "hopper_mean_pressure_pa")}))
    elif command == "table" and len(sys.argv) > 2:
        table(sys.argv[2:])
    elif command == "compare" and len(sys.argv) > 2:
        compare(sys.argv[2:])
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
