#!/usr/bin/env bash
# silo_dem as a ROS 2 package (README "In a ROS 2 workspace"), without a ROS distribution:
# a colcon workspace in a temporary directory holds this repository (a symbolic link) under
# src/, the stand-in interface packages of stand_in/ and the consumer package of consumer/;
# colcon builds it with Debian's real ament_cmake and rosidl (C and C++ generators), reusing
# this repository's target/ for the Cargo build. Then the generated headers, a C and a C++
# program built against them, the install tree (binary, launch files, params, ament index) and
# the launch files (check_launch.py) are checked.
#
#   bash tests/colcon/check.sh            (or: bash tests/run.sh --colcon)
#
# Needs: apt-get install ament-cmake rosidl-cmake rosidl-generator-c-cpp python3-rosidl
# python3-ament-index; pip install -r tests/colcon/requirements.txt (SILO_DEM_COLCON names
# the colcon to use). Prints one line per check and closes with "colcon: N passed, N failed";
# the exit status is non-zero when a check failed. The workspace is removed when all passed.
set -uo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
here="$repo/tests/colcon"
colcon="${SILO_DEM_COLCON:-colcon}"
# The Python that has Debian's rosidl and ament modules (ament_cmake runs its scripts with it).
rosidl_python="${SILO_DEM_ROSIDL_PYTHON:-/usr/bin/python3}"
launch_python="${SILO_DEM_LAUNCH_PYTHON:-$rosidl_python}"
target_dir="${CARGO_TARGET_DIR:-$repo/target}"
ws="$(mktemp -d "${TMPDIR:-/tmp}/silo-dem-colcon.XXXXXX")"
log="$ws/checks.log"
passed=0
failed=0

# check WHAT COMMAND...: one counted check; the command's output goes to the log.
check() {
    local what="$1"
    shift
    echo "### $what" >>"$log"
    if "$@" >>"$log" 2>&1; then
        echo "ok - $what"
        passed=$((passed + 1))
    else
        echo "FAIL - $what (log: $log)"
        failed=$((failed + 1))
    fi
}

finish() {
    echo "colcon: $passed passed, $failed failed"
    if [ "$failed" -eq 0 ]; then
        rm -rf "$ws"
    else
        echo "workspace kept for inspection: $ws"
    fi
    [ "$failed" -eq 0 ]
    exit
}

mkdir -p "$ws/src"
ln -s "$repo" "$ws/src/silo_dem"
cp -r "$here/stand_in" "$ws/src/stand_in"
cp -r "$here/consumer" "$ws/src/silo_dem_msgs_check"

# build COLCON-ARGS...: colcon build in the workspace, with Debian's Python for ament's and
# rosidl's scripts and this repository's target/ for the cargo step.
build() {
    (cd "$ws" && "$colcon" build --event-handlers console_direct+ "$@" \
        --cmake-args "-DPython3_EXECUTABLE=$rosidl_python" "-DSILO_DEM_CARGO_TARGET_DIR=$target_dir")
}
check "colcon build of the stand-in packages" \
    build --packages-up-to builtin_interfaces std_msgs geometry_msgs rosidl_default_runtime
check "colcon's package selection is honoured (silo_dem not built yet)" \
    test ! -e "$ws/install/silo_dem"
start=$(date +%s)
check "colcon build --packages-select silo_dem" build --packages-select silo_dem
echo "# colcon build --packages-select silo_dem: $(($(date +%s) - start)) s"
check "colcon build of a downstream package (find_package(silo_dem))" \
    build --packages-select silo_dem_msgs_check
if [ ! -d "$ws/install/silo_dem" ]; then
    finish
fi
set +u
check "source install/setup.bash" . "$ws/install/setup.bash"
set -u
prefix="$ws/install/silo_dem"

for msg in wall_pressure discharge_rate insert_state flow_control; do
    check "C and C++ headers generated: silo_dem/msg/$msg.h, .hpp" \
        test -f "$prefix/include/silo_dem/silo_dem/msg/$msg.h" -a \
        -f "$prefix/include/silo_dem/silo_dem/msg/$msg.hpp"
done
for msg in WallPressure DischargeRate InsertState FlowControl; do
    check "definitions installed: share/silo_dem/msg/$msg.msg, .idl" \
        test -f "$prefix/share/silo_dem/msg/$msg.msg" -a -f "$prefix/share/silo_dem/msg/$msg.idl"
done
consumer="$ws/install/silo_dem_msgs_check/lib/silo_dem_msgs_check"
check "a C++ program fills WallPressure, DischargeRate, InsertState and reads them back" \
    sh -c "'$consumer/wall_pressure_cpp' | grep -qx ok"
check "a C program fills and copies a WallPressure through the generated C library" \
    sh -c "'$consumer/wall_pressure_c' | grep -qx ok"
check "ament index lists silo_dem and its interfaces" \
    sh -c "test -f '$prefix/share/ament_index/resource_index/packages/silo_dem' &&
           grep -qx 'msg/WallPressure.msg' '$prefix/share/ament_index/resource_index/rosidl_interfaces/silo_dem'"
# ros2 run looks up <package prefix>/lib/<package>/<executable> through the ament index.
run_exe() {
    local exe
    exe="$("$rosidl_python" -c 'from ament_index_python.packages import get_package_prefix
print(get_package_prefix("silo_dem") + "/lib/silo_dem/silo-dem")')" &&
        test -x "$exe" && "$exe" config --set insert.vertex_angle_deg=90 | grep -q 'vertex_angle_deg: 90'
}
check "lib/silo_dem/silo-dem found as ros2 run finds it, and runs (silo-dem config)" run_exe
installed_files() {
    local f
    for f in silo_dem.launch.py silo_dem.launch.xml flow_control.launch.py flow_control.launch.xml params.yaml; do
        cmp "$repo/launch_config/$f" "$prefix/share/silo_dem/$f" || return 1
    done
    diff -r "$repo/launch_config/paper_cases" "$prefix/share/silo_dem/paper_cases"
}
check "share/silo_dem has the launch files, params.yaml and paper_cases/" installed_files
check "build/ install/ log/ in the repository root are ignored by git" \
    sh -c "! git -C '$repo' rev-parse --git-dir >/dev/null 2>&1 ||
           for d in build install log; do git -C '$repo' check-ignore -q \$d/x || exit 1; done"

# The launch files: their own check lines, counted here.
launch_out="$("$launch_python" "$here/check_launch.py" "$prefix/share/silo_dem" "$repo/launch_config" 2>&1)"
echo "$launch_out"
passed=$((passed + $(grep -c '^ok - ' <<<"$launch_out")))
failed=$((failed + $(grep -c '^FAIL - ' <<<"$launch_out")))
if ! grep -qE '^(ok|FAIL) - ' <<<"$launch_out"; then
    echo "FAIL - check_launch.py ran no check"
    failed=$((failed + 1))
fi
finish
