#!/usr/bin/env bash
# A real colcon build of the package, then a start of the installed node.
#
#   bash scripts/colcon_check.sh          (VSE_KEEP=1 keeps the temp dir)
#
# 1. Copies the repository (without .venv, .git, build outputs) into a temp dir and
#    builds it with colcon (ament_python via colcon-ros) with the venv's python.
# 2. Checks the install tree: console script, package.xml, launch and config files.
# 3. Starts install/vehicle_state_estimator/lib/vehicle_state_estimator/vehicle_state_estimator
#    with the installed config/bmw_320i.yaml, waits for its start line and for a
#    /diagnostics message, then stops it with SIGINT (it must exit cleanly).
# 4. Starts it again under the namespace /car1: the /** file must apply (no "no
#    parameter came" warning) and the inputs must resolve to /car1/...
# Exits non-zero on any failure.
set -euo pipefail

REPO="$(cd "$(dirname "$0")/.." && pwd)"
VENV="${VSE_VENV:-$REPO/.venv}"
PYTHON="$VENV/bin/python"
export PATH="$VENV/bin:$PATH"
PKG=vehicle_state_estimator
START_TIMEOUT="${VSE_START_TIMEOUT:-120}"  # s: the first start compiles the numba kernels

WORK="$(mktemp -d "${TMPDIR:-/tmp}/vse_colcon_check.XXXXXX")"
NODE_PID=""
cleanup() {
    if [[ -n "$NODE_PID" ]] && kill -0 "$NODE_PID" 2>/dev/null; then
        kill -KILL "$NODE_PID" 2>/dev/null || true
    fi
    if [[ "${VSE_KEEP:-0}" != 1 ]]; then rm -rf "$WORK"; else echo "kept $WORK"; fi
}
trap cleanup EXIT
fail() { echo "colcon_check: FAIL: $*" >&2; exit 1; }

echo "colcon_check: building in $WORK"
mkdir -p "$WORK/src/$PKG"
(cd "$REPO" && tar --exclude=./.venv --exclude=./.git --exclude=./build --exclude=./install \
    --exclude=./log --exclude=./out --exclude='__pycache__' --exclude=./.ruff_cache \
    --exclude=./.pytest_cache -cf - .) | tar -xf - -C "$WORK/src/$PKG"
cd "$WORK"
colcon --log-base log build --base-paths src --build-base build --install-base install \
    --packages-select "$PKG" --event-handlers console_cohesion- >build.log 2>&1 \
    || { cat build.log; fail "colcon build"; }
grep -q "1 package finished" build.log || { cat build.log; fail "colcon did not build $PKG"; }

PREFIX="$WORK/install/$PKG"
EXE="$PREFIX/lib/$PKG/$PKG"
SHARE="$PREFIX/share/$PKG"
for f in "$EXE" "$PREFIX/lib/$PKG/vse-play" "$SHARE/package.xml" \
         "$SHARE/launch/estimator.launch.py" "$SHARE/config/bmw_320i.yaml" \
         "$SHARE/rosdep/vehicle_state_estimator.yaml" \
         "$PREFIX/share/ament_index/resource_index/packages/$PKG"; do
    [[ -e "$f" ]] || fail "missing $f"
done
[[ -x "$EXE" ]] || fail "$EXE is not executable"
"$PYTHON" -m py_compile "$SHARE/launch/estimator.launch.py" || fail "launch file syntax"
echo "colcon_check: build ok, install tree ok"

set +u
# shellcheck disable=SC1091
source "$WORK/install/setup.bash"
set -u
export ROS_DOMAIN_ID="$((150 + RANDOM % 80))"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export RCUTILS_LOGGING_BUFFERED_STREAM=0
cd "$WORK"  # not the repository: the installed package must be the one imported

"$EXE" --ros-args --params-file "$SHARE/config/bmw_320i.yaml" -p diagnostics_period:=0.2 \
    >node.log 2>&1 &
NODE_PID=$!

"$PYTHON" - "$START_TIMEOUT" "$NODE_PID" <<'EOF' || { cat node.log; fail "no /diagnostics from the node"; }
"""Wait for a /diagnostics message of the node (or for the node to die)."""
import os
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray

timeout, pid = float(sys.argv[1]), int(sys.argv[2])
rclpy.init()
node = rclpy.create_node("vse_colcon_check_listener")
got = []
node.create_subscription(
    DiagnosticArray,
    "/diagnostics",
    lambda m: got.extend(s.name for s in m.status if s.name.startswith("vehicle_state_estimator")),
    10,
)
end = time.monotonic() + timeout
while not got and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.2)
    try:
        os.kill(pid, 0)
    except OSError:
        print("node exited", file=sys.stderr)
        break
print(f"diagnostics statuses: {sorted(set(got))}")
node.destroy_node()
rclpy.shutdown()
sys.exit(0 if got else 1)
EOF
grep -q "\[$PKG\]: started: " node.log || { cat node.log; fail "no start line"; }
grep -m1 "started: " node.log

kill -INT "$NODE_PID"
for _ in $(seq 50); do kill -0 "$NODE_PID" 2>/dev/null || break; sleep 0.2; done
if kill -0 "$NODE_PID" 2>/dev/null; then fail "node ignored SIGINT"; fi
status=0
wait "$NODE_PID" || status=$?
NODE_PID=""
[[ "$status" == 0 ]] || { cat node.log; fail "node exit status $status"; }
# 4. The installed node in a namespace reads the same /** file and resolves its inputs there.
"$EXE" --ros-args -r __ns:=/car1 --params-file "$SHARE/config/bmw_320i.yaml" >node_ns.log 2>&1 &
NODE_PID=$!
for _ in $(seq $((START_TIMEOUT * 5))); do
    grep -q "started: " node_ns.log && break
    kill -0 "$NODE_PID" 2>/dev/null || break
    sleep 0.2
done
grep -q "started: .*/car1/imu/data" node_ns.log || { cat node_ns.log; fail "namespaced start"; }
if grep -q "no parameter came" node_ns.log; then cat node_ns.log; fail "file ignored under /car1"; fi
kill -INT "$NODE_PID"
for _ in $(seq 50); do kill -0 "$NODE_PID" 2>/dev/null || break; sleep 0.2; done
status=0
wait "$NODE_PID" || status=$?
NODE_PID=""
[[ "$status" == 0 ]] || { cat node_ns.log; fail "namespaced node exit status $status"; }
echo "colcon_check: OK (node started, published diagnostics, stopped cleanly; namespaced start ok)"
