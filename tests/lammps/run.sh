#!/bin/sh
# Runs the LAMMPS reference deck for the given seeds and reduces each run to
# tests/lammps/results/lammps-seed-N/result.json (with its small inputs: meta.json, flow.txt,
# hopper.txt, log.lammps.gz).
#   tests/lammps/run.sh [SEED...]        (default: seed 1; COUNT=2000 particles by default)
# Needs Debian's `lammps` (binary lmp, GRANULAR package) and python3.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
lmp=${LMP:-lmp}
count=${COUNT:-2000}
command -v "$lmp" >/dev/null || { echo "run.sh: $lmp not found (apt-get install lammps)" >&2; exit 2; }
version=$("$lmp" -h | sed -n 's/^Large-scale Atomic\/Molecular Massively Parallel Simulator - //p' | head -1)
[ $# -gt 0 ] || set -- 1
for seed in "$@"; do
    dir="$here/results/lammps-seed-$seed"
    mkdir -p "$dir"
    echo "LAMMPS ($version)" > "$dir/lammps_version.txt"
    python3 "$here/reference.py" fill "$seed" "$count" "$dir/fill.data"
    (cd "$dir" && OMP_NUM_THREADS=1 "$lmp" -in "$here/silo.in" -log log.lammps -screen none \
        -var seed "$seed" -var data "$dir/fill.data" -var dir "$dir")
    rm -f "$dir/fill.data"
    gzip -f "$dir/log.lammps"
    python3 "$here/reference.py" reduce-lammps "$dir"
done
