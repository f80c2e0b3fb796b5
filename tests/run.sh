#!/usr/bin/env bash
# The whole test suite on a fresh machine: the Python peers (Cyclone DDS, the MCAP readers,
# rosbags, iceoryx2) in a venv, then every Rust test in release mode (the physics tests
# simulate hundreds of thousands of steps).
#
#   bash tests/run.sh [--colcon] [--security] [--mpi] [cargo test arguments...]
#
# This script's own flags come first and switch on optional suites (CI sets them):
#   --colcon   the ROS 2 package test, tests/colcon/check.sh (needs Debian's ament-cmake,
#              rosidl-cmake, rosidl-generator-c-cpp, python3-rosidl, python3-ament-index)
#   --security SROS2: the `security` feature's unit tests and tests/sros2.rs (needs libssl-dev
#              and pkg-config to build, openssl to make the keystores)
#   --mpi      the `mpi` feature's unit tests, tests/mpi.rs, tests/mpi_node.rs and tests/mpi_shm.rs
#              under mpirun (needs libopenmpi-dev and libclang-dev to build, openmpi-bin to run)
# Everything from the first other argument on goes to cargo test, as before.
set -euo pipefail
cd "$(dirname "$0")/.."
colcon=false
security=false
mpi=false
while [ $# -gt 0 ]; do
    case "$1" in
        --colcon) colcon=true ;;
        --security) security=true ;;
        --mpi) mpi=true ;;
        *) break ;;
    esac
    shift
done
venv="${SILO_DEM_VENV:-target/test-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
venv="$(cd "$venv" && pwd)"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
if $colcon; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/colcon/requirements.txt
fi
export SILO_DEM_PYTHON="$venv/bin/python"
# Examples too: the shared-memory and recording tests run some of them as separate processes.
cargo build --release --all-targets
log=target/test-output.log
status=0
cargo test --release --no-fail-fast --lib --bins --tests -- --test-threads 2 "$@" 2>&1 | tee "$log" || status=$?
if $colcon; then
    # After cargo's build, so that the package's cargo step finds target/ up to date.
    SILO_DEM_COLCON="$venv/bin/colcon" bash tests/colcon/check.sh 2>&1 | tee -a "$log" || status=1
fi
if $security; then
    # After the others: it relinks target/release/silo-dem with the feature.
    cargo build --release --features security --bin silo-dem --example sros2_peer
    cargo test --release --no-fail-fast --features security --lib -- --test-threads 2 ros:: \
        2>&1 | tee -a "$log" || status=$?
    cargo test --release --no-fail-fast --features security --test sros2 -- --test-threads 2 \
        2>&1 | tee -a "$log" || status=$?
fi
if $mpi; then
    # After the others: it relinks target/release/silo-dem with the feature.
    cargo build --release --features mpi --bin silo-dem
    cargo test --release --no-fail-fast --features mpi --lib -- --test-threads 2 domain:: \
        2>&1 | tee -a "$log" || status=$?
    cargo test --release --no-fail-fast --features mpi --test mpi -- --test-threads 1 \
        2>&1 | tee -a "$log" || status=$?
    cargo test --release --no-fail-fast --features mpi --test mpi_node -- --test-threads 1 \
        2>&1 | tee -a "$log" || status=$?
    cargo test --release --no-fail-fast --features mpi --test mpi_shm -- --test-threads 1 \
        2>&1 | tee -a "$log" || status=$?
fi
# One closing line for the whole suite (cargo prints one per test binary, check.sh its own).
awk '/^test result:|^colcon: [0-9]+ passed/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { printf "all tests: %d passed, %d failed\n", p, f }' "$log"
exit "$status"
