#!/usr/bin/env bash
# The ROS 2 figures of docs/ros2-figures.md (issue #15), measured inside a private network namespace
# (invariant 7: DDS never leaves it; same set-up as tests/it/netns.rs).
#
#   scripts/ros_figures.sh [OUT_DIR]
#
# tests/python/ros2_peer.py (rclpy, jazzy wheels) publishes at the challenge's rates: camera
# 1920x640 bgr8 at 10 Hz, /registered_scan and /terrain_map 5 Hz (PCL-padded XYZI, SCAN_POINTS
# points), odometry 200 Hz, every message stamped with CLOCK_REALTIME at publish. Beside it the test
# binary runs `ros2_rclpy::figures_child`: the library's RosPlatform (RosParams defaults) drained
# every POLL_MS into a WorldState. It writes OUT_DIR/figures.json (discovery, publish-to-world
# latency, per-thread CPU); the peer's own counts are in OUT_DIR/peer.jsonl. Needs the ROS venv:
# EMBODIED_NAV_ROS_PYTHON (scripts/test.sh makes target/ros-venv).
#
# Knobs (environment): WARMUP_S (5), WINDOW_S (20), POLL_MS (5), SCAN_POINTS (5600: a VLP-16 sweep
# of 350 samples x 16 rings), ROS_DOMAIN_ID (91), IT_BIN (an already built tests/it binary: skips
# the cargo build).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
py="${EMBODIED_NAV_ROS_PYTHON:-$root/target/ros-venv/bin/python}"
[ -x "$py" ] || { echo "no ROS python at $py (set EMBODIED_NAV_ROS_PYTHON or run scripts/test.sh)" >&2; exit 2; }
out="${1:-$(mktemp -d -t ros-figures.XXXXXX)}"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
bin="${IT_BIN:-}"
[ -n "$bin" ] || bin="$(cargo test --test it --no-run --message-format=json 2>/dev/null |
  "$py" -c 'import json,sys
for l in sys.stdin:
    try: m = json.loads(l)
    except ValueError: continue
    if m.get("reason") == "compiler-artifact" and m.get("target", {}).get("name") == "it" and m.get("executable"):
        print(m["executable"])' | tail -1)"
[ -x "$bin" ] || { echo "could not build the test binary" >&2; exit 2; }
export PY="$py" BIN="$bin" OUT="$out"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-91}" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export EMBODIED_NAV_CHILD_DIR="$out" EMBODIED_NAV_FIG_CLK_TCK="$(getconf CLK_TCK)"
export EMBODIED_NAV_FIG_WARMUP_S="${WARMUP_S:-5}" EMBODIED_NAV_FIG_WINDOW_S="${WINDOW_S:-20}"
export EMBODIED_NAV_FIG_POLL_MS="${POLL_MS:-5}" SCAN_POINTS="${SCAN_POINTS:-5600}"
export RUST_LOG="${RUST_LOG:-warn,rustdds=off}"
duration=$((EMBODIED_NAV_FIG_WARMUP_S + EMBODIED_NAV_FIG_WINDOW_S + 40))
export DURATION="$duration"
unshare -rn -- bash -c '
set -u
ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo || exit 97
export EMBODIED_NAV_FIG_T0_NS="$(date +%s%N)"
"$PY" tests/python/ros2_peer.py --stamp-clock realtime --duration-s "$DURATION" --report-every-s 5 \
  --odom-hz 200 --scan-hz 5 --terrain-hz 5 --camera-hz 10 --width 1920 --height 640 \
  --scan-points "$SCAN_POINTS" > "$OUT/peer.jsonl" 2> "$OUT/peer.err" &
peer=$!
"$BIN" ros2_rclpy::figures_child --exact --ignored --nocapture --test-threads 1 > "$OUT/child.log" 2>&1
rc=$?
# The peer publishes until stopped: its CPU over the run, then stop it.
ps -o pid,etimes,times,pcpu,comm -p "$peer" > "$OUT/peer.ps" 2>/dev/null || true
kill -TERM "$peer" 2>/dev/null; wait "$peer"
exit $rc
'
"$py" - "$out" <<'PY'
import json, sys
out = sys.argv[1]
f = json.load(open(f"{out}/figures.json"))
sent = {}
for line in open(f"{out}/peer.jsonl"):
    try: v = json.loads(line)
    except ValueError: continue
    if v.get("event") in ("sent", "exit"): sent = v.get("sent", sent)
print(json.dumps(f, indent=1, sort_keys=True))
print("peer sent (whole run):", json.dumps(sent, sort_keys=True))
print("figures in", out)
PY
