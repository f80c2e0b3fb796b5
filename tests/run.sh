#!/usr/bin/env bash
# The whole test suite on a fresh machine: the Python peers (Cyclone DDS, the MCAP readers,
# rosbags, iceoryx2) in a venv, then every Rust test in release mode (the physics tests
# simulate hundreds of thousands of steps).
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${SILO_DEM_VENV:-target/test-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
export SILO_DEM_PYTHON="$PWD/$venv/bin/python"
# Examples too: the shared-memory and recording tests run some of them as separate processes.
cargo build --release --all-targets
log=target/test-output.log
status=0
cargo test --release --lib --bins --tests -- --test-threads 2 "$@" 2>&1 | tee "$log" || status=$?
# One closing line for the whole suite (cargo prints one per test binary).
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i } }
     END { printf "all tests: %d passed, %d failed\n", p, f }' "$log"
exit "$status"
