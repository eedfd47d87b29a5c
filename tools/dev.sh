#!/usr/bin/env bash
# Set up, demo and test polytope_planner on a fresh Debian 12 machine (as root) or a prepared one.
#
#   tools/dev.sh setup   Debian packages, virtual environment, catkin workspace (idempotent)
#   tools/dev.sh demo    setup, then plan on a map the package generates itself
#   tools/dev.sh test    setup, then lint, unit/property tests and rostests
#   tools/dev.sh fuzz    setup, then the long fuzz run (HYPOTHESIS_PROFILE=long, >= 10,000 cases)
#   tools/dev.sh stress  setup, then 60 s of 20 plan requests/s while the map changes every second
#   tools/dev.sh bench   setup, then the full benchmark against the peers (writes benchmark/)
#   tools/dev.sh env     print the lines to source for an interactive shell
#
# Everything is built below build/ (ignored by git): build/venv, build/ws (catkin workspace with
# this package linked in). Each step is skipped when its stamp is newer than its inputs.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="$REPO/build"
VENV="$BUILD/venv"
WS="$BUILD/ws"
STAMPS="$BUILD/stamps"
mkdir -p "$STAMPS"

log() { printf '\033[1m[dev] %s\033[0m\n' "$*" >&2; }

APT_PACKAGES=(
  # ROS 1 (Debian's own packages)
  catkin ros-core-dev python3-catkin-pkg python3-rospkg python3-rospy python3-rostest
  python3-roslaunch python3-rosmaster rosbash python3-genmsg python3-genpy python3-gencpp
  ros-message-generation ros-message-runtime
  python3-std-msgs python3-geometry-msgs python3-nav-msgs python3-visualization-msgs
  python3-tf2-ros python3-move-base-msgs python3-actionlib
  # C++ side (the move_base bridge)
  libroscpp-dev pluginlib-dev libclass-loader-dev libstd-msgs-dev libgeometry-msgs-dev
  libnav-msgs-dev libtf2-ros-dev libtf2-geometry-msgs-dev librostest-dev googletest libgtest-dev
  # solver stack for cyipopt
  coinor-libipopt-dev liblapack-dev libblas-dev pkg-config gfortran
  # build tools and Python
  build-essential cmake python3-dev python3-venv
)

step_apt() {
  local missing=()
  for p in "${APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then return; fi
  log "apt: installing ${#missing[@]} packages: ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

step_venv() {
  local stamp="$STAMPS/venv"
  if [ -x "$VENV/bin/python" ] && [ "$stamp" -nt "$REPO/requirements.txt" ] \
      && [ "$stamp" -nt "$REPO/requirements-dev.txt" ]; then return; fi
  log "venv: $VENV (system site packages, pinned requirements)"
  [ -x "$VENV/bin/python" ] || /usr/bin/python3 -m venv --system-site-packages "$VENV"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
    -r "$REPO/requirements.txt" -r "$REPO/requirements-dev.txt"
  touch "$stamp"
}

ros_env() {
  # catkin's CMake runs python3 from PATH: Debian's first, then the venv for the nodes.
  set +u
  # shellcheck disable=SC1091
  [ -f "$WS/devel/setup.bash" ] && source "$WS/devel/setup.bash"
  set -u
  export PATH="$VENV/bin:/usr/bin:$PATH"
  export ROS_HOME="$BUILD/ros_home"
  export ROS_LOG_DIR="$BUILD/ros_home/log"
}

step_ws() {
  mkdir -p "$WS/src"
  # The package in the workspace is a directory of links to the repository's top-level items,
  # all but build/ itself: a link to the whole repository would contain the workspace again,
  # and roslaunch's resource search (os.walk with followlinks) would loop through it.
  local view="$WS/src/polytope_planner"
  [ -L "$view" ] && rm -f "$view"
  mkdir -p "$view"
  find "$view" -maxdepth 1 -type l ! -exec test -e {} \; -delete  # items since removed
  local item
  for item in "$REPO"/* "$REPO"/.ci; do
    [ -e "$item" ] || continue
    [ "$(basename "$item")" = build ] && continue
    ln -sfn "$item" "$view/$(basename "$item")"
  done
  # wire-compatible jsk_recognition_msgs where the upstream package is missing
  if PATH=/usr/bin:$PATH ROS_PACKAGE_PATH=/usr/share rospack find jsk_recognition_msgs \
      >/dev/null 2>&1; then
    rm -f "$WS/src/jsk_recognition_msgs"
  else
    ln -sfn "$REPO/tools/jsk_recognition_msgs" "$WS/src/jsk_recognition_msgs"
  fi
  local stamp="$STAMPS/catkin"
  local newer
  newer=$(find "$REPO/CMakeLists.txt" "$REPO/package.xml" "$REPO/setup.py" "$REPO/msg" "$REPO/srv" \
    "$REPO/scripts" "$REPO/include" "$REPO/src/cpp" "$REPO/bgp_plugin.xml" "$REPO/test/rostest" "$REPO/test/cpp" \
    "$REPO/tools/jsk_recognition_msgs" -newer "$stamp" 2>/dev/null | head -1 || true)
  if [ -f "$stamp" ] && [ -z "$newer" ] && [ -f "$WS/devel/setup.bash" ]; then return; fi
  log "catkin_make in $WS"
  (
    cd "$WS"
    PATH=/usr/bin:$PATH catkin_make -DPYTHON_EXECUTABLE="$VENV/bin/python" \
      -DCMAKE_BUILD_TYPE=Release -DCATKIN_ENABLE_TESTING=ON >"$BUILD/catkin_make.log" 2>&1 \
      || { tail -40 "$BUILD/catkin_make.log"; exit 1; }
    PATH=/usr/bin:$PATH catkin_make tests -DPYTHON_EXECUTABLE="$VENV/bin/python" \
      >>"$BUILD/catkin_make.log" 2>&1 || { tail -40 "$BUILD/catkin_make.log"; exit 1; }
  )
  touch "$stamp"
}

setup() {
  step_apt
  step_venv
  step_ws
}

cmd_demo() {
  setup
  ros_env
  local out="$BUILD/demo"
  mkdir -p "$out"
  log "demo: polytope map + path on the package's own demo map"
  "$VENV/bin/python" -m polytope_planner.app.cli --demo --plot "$out/demo.png" --json "$out/demo.json"
  log "figure: $out/demo.png  result: $out/demo.json"
}

cmd_lint() {
  log "lint: ruff check, ruff format --check, catkin_lint"
  "$VENV/bin/ruff" check "$REPO/src" "$REPO/test" "$REPO/scripts" "$REPO/benchmark" "$REPO/tools"
  "$VENV/bin/ruff" format --check "$REPO/src" "$REPO/test" "$REPO/scripts" "$REPO/benchmark" \
    "$REPO/tools"
  (cd "$WS/src" && PATH="$VENV/bin:/usr/bin:$PATH" catkin_lint -q -W1 --strict \
    --ignore missing_depend,unknown_package,unconfigured_build_depend polytope_planner)
}

cmd_unit() {
  log "unit and property tests (pytest, no roscore)"
  (cd "$REPO" && "$VENV/bin/python" -m pytest -q -p no:cacheprovider test/unit "$@")
}

cmd_rostest() {
  log "rostests (catkin run_tests, real roscore)"
  ros_env
  rm -rf "$WS/build/test_results"
  (cd "$WS" && PATH=$VENV/bin:/usr/bin:$PATH catkin_make run_tests -DPYTHON_EXECUTABLE="$VENV/bin/python" \
    >"$BUILD/run_tests.log" 2>&1) || true
  grep -E "^\[ROSTEST\]|^\[ROSUNIT\]|SUMMARY|RESULT|FAILURE|ERROR" "$BUILD/run_tests.log" | tail -40 || true
  catkin_test_results --verbose "$WS/build/test_results" || {
    tail -80 "$BUILD/run_tests.log"; return 1; }
}

cmd_bench_smoke() {
  log "benchmark smoke run (one small map, with the peer planners)"
  "$VENV/bin/python" "$REPO/benchmark/run_benchmark.py" --smoke
}

cmd_test() {
  setup
  ros_env
  cmd_lint
  cmd_unit
  cmd_rostest
  cmd_bench_smoke
  log "all tests passed"
}

case "${1:-}" in
  setup) setup ;;
  demo) cmd_demo ;;
  test) cmd_test ;;
  lint) setup; ros_env; cmd_lint ;;
  unit) setup; shift; cmd_unit "$@" ;;
  rostest) setup; cmd_rostest ;;
  fuzz) setup; FUZZ_EXAMPLES="${FUZZ_EXAMPLES:-10000}" HYPOTHESIS_PROFILE=long cmd_unit -k fuzz \
    --hypothesis-show-statistics ;;
  bench) setup; "$VENV/bin/python" "$REPO/benchmark/run_benchmark.py" ;;
  stress)
    setup; ros_env
    rostest polytope_planner planner_stress.test report:="$BUILD/stress.json"
    cat "$BUILD/stress.json" ;;
  env) echo "source $WS/devel/setup.bash; export PATH=$VENV/bin:/usr/bin:\$PATH" ;;
  *) sed -n '2,12p' "$0"; exit 2 ;;
esac
