#!/usr/bin/env bash
# Soak test (not in CI): a running `silo-dem node` for N minutes with a parameter change every
# second (tests/python/soak_peer.py, Cyclone DDS), RSS sampled, /clock checked for going
# backwards, ERROR/WARN log lines counted, and a summary at the end.
#
#   bash tests/soak.sh MINUTES [--set key=value]...     (extra --set go to the node)
#
# Needs SILO_DEM_PYTHON (or SILO_DEM_VENV) with cyclonedds, as tests/run.sh. The node is the
# small test silo on one solver thread, paced (real_time_factor) so that it leaves the machine
# some room; SOAK_DOMAIN picks the DDS domain (default 77), SOAK_BIN the binary (default
# target/release/silo-dem). Writes target/soak/<UTC time>/: node.log, rss.csv (wall s, RSS kB,
# node CPU s), peer.json and summary.txt; exits non-zero on a failure or an ERROR log line.
set -euo pipefail
cd "$(dirname "$0")/.."
minutes="${1:?usage: bash tests/soak.sh MINUTES [--set key=value]...}"
shift
python="${SILO_DEM_PYTHON:-${SILO_DEM_VENV:-target/test-venv}/bin/python}"
domain="${SOAK_DOMAIN:-77}"
bin="${SOAK_BIN:-target/release/silo-dem}"
[ -x "$bin" ] || cargo build --release
out="target/soak/$(date -u +%Y%m%dT%H%M%SZ)"
mkdir -p "$out"
ROS_DOMAIN_ID="$domain" RUST_LOG="${RUST_LOG:-info}" "$bin" node \
    --set particles.count=600 --set silo.width_m=0.2 \
    --set fill.cache_dir=target/silo-dem-fills --set insert.max_angle_rate_deg_per_s=300 \
    --set publish_rate_hz=100 --set solver.threads=1 --set real_time_factor=0.05 \
    --set shm.enabled=false "$@" >/dev/null 2>"$out/node.log" &
node=$!
trap 'kill "$node" 2>/dev/null || true' EXIT
# Ready once the solver discharges (the first fill takes a minute; it is cached afterwards).
for _ in $(seq 300); do
    grep -q "discharging" "$out/node.log" && break
    kill -0 "$node" 2>/dev/null || { echo "soak: node exited at start:"; cat "$out/node.log"; exit 1; }
    sleep 1
done
grep -q "discharging" "$out/node.log" || { echo "soak: node not discharging after 300 s"; exit 1; }
start=$(date +%s)
echo "wall_s,rss_kb,cpu_s" >"$out/rss.csv"
tck=$(getconf CLK_TCK)
(
    while kill -0 "$node" 2>/dev/null; do
        rss=$(awk '/^VmRSS:/ { print $2 }' "/proc/$node/status" 2>/dev/null) || break
        # utime + stime: fields 14 and 15 of /proc/PID/stat (the name in field 2 has no spaces).
        cpu=$(awk -v t="$tck" '{ printf "%.1f", ($14 + $15) / t }' "/proc/$node/stat" 2>/dev/null) || break
        [ -n "$rss" ] && echo "$(($(date +%s) - start)),$rss,$cpu" >>"$out/rss.csv"
        sleep 10
    done
) &
sampler=$!
peer_status=0
"$python" tests/python/soak_peer.py --minutes "$minutes" --domain "$domain" >"$out/peer.json" || peer_status=$?
kill -INT "$node"
node_status=0
wait "$node" || node_status=$?
trap - EXIT
kill "$sampler" 2>/dev/null || true
wait "$sampler" 2>/dev/null || true
errors=$(grep -c " ERROR " "$out/node.log" || true)
warns=$(grep -c " WARN " "$out/node.log" || true)
rss_first=$(awk -F, 'NR == 2 { print $2 }' "$out/rss.csv")
rss_last=$(awk -F, 'NR > 1 { v = $2 } END { print v }' "$out/rss.csv")
rss_max=$(awk -F, 'NR > 1 && $2 > m { m = $2 } END { print m }' "$out/rss.csv")
{
    echo "soak: $minutes min, node exit $node_status, peer exit $peer_status"
    echo "rss_kb: first $rss_first, last $rss_last, max $rss_max ($(($(wc -l <"$out/rss.csv") - 1)) samples)"
    echo "node cpu: $(awk -F, 'NR > 1 { c = $3; w = $1 } END { if (w > 0) printf "%s s in %s s of wall time (%.0f %% of a core)", c, w, 100 * c / w }' "$out/rss.csv")"
    echo "log: $errors ERROR lines, $warns WARN lines"
    echo "peer: $(cat "$out/peer.json")"
} | tee "$out/summary.txt"
echo "soak: files in $out"
[ "$node_status" -eq 0 ] && [ "$peer_status" -eq 0 ] && [ "$errors" -eq 0 ]
