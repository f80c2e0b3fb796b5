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
cargo build --release --all-targets
cargo test --release --all-targets -- --test-threads 2 "$@"
