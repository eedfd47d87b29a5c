#!/usr/bin/env bash
# Set up, demo and test polytope_planner on a fresh Debian 12 machine (as root) or a prepared one.
#
#   tools/dev.sh setup   Debian packages, virtual environment, catkin workspace (idempotent)
#   tools/dev.sh demo    setup, then plan on a map the package generates itself
#   tools/dev.sh test    setup, then lint, unit/property tests, rostests, the polytope-plan check,
#                        and the unit tests + CLI demo + node rostests again under Python 3.8 and
#                        3.12 (py38, py312)
#   tools/dev.sh py38    setup, then the unit tests, the CLI demo and the node rostests (nodes only)
#                        under Python 3.8 (ROS Noetic: Ubuntu 20.04's apt versions held +
#                        requirements-noetic.txt) [pytest args]
#   tools/dev.sh py312   the same under Python 3.12 (Ubuntu 24.04's apt versions held)
#   tools/dev.sh fuzz    setup, then the long fuzz run (HYPOTHESIS_PROFILE=long, >= 10,000 cases)
#   tools/dev.sh stress  setup, then 60 s of 20 plan requests/s while the map changes every second
#   tools/dev.sh bench   setup, then the full benchmark against the peers (writes benchmark/)
#   tools/dev.sh env     print the lines to source for an interactive shell
#   tools/dev.sh deps    where CMake finds each optional dependency (nav_core, move_base, ...):
#                        `setup` rebuilds the workspace from a fresh CMake cache when this changes
#
# Everything is built below build/ (ignored by git): build/venv, build/ws (catkin workspace with
# this package linked in), build/venv38 and build/venv312. Each step is skipped when its stamp is
# newer than its inputs. DEV_PYTHONS="3.8 3.12" (the default) picks the extra Pythons of `test`.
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
  python3-map-msgs python3-tf2-ros python3-move-base-msgs python3-actionlib
  python3-sensor-msgs  # scripts/fake_laser_scan
  # C++ side (the move_base bridge)
  libroscpp-dev pluginlib-dev libclass-loader-dev libstd-msgs-dev libgeometry-msgs-dev
  libnav-msgs-dev libmap-msgs-dev libtf2-ros-dev libtf2-geometry-msgs-dev librostest-dev googletest libgtest-dev
  # solver stack for cyipopt
  coinor-libipopt-dev liblapack-dev libblas-dev pkg-config gfortran
  # build tools and Python (python3-wheel: the venv's `pip install --no-build-isolation -e .`)
  build-essential cmake python3-dev python3-venv python3-wheel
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

newer_than() {  # STAMP FILE...: true when STAMP exists and is newer than every FILE
  local stamp="$1" f
  shift
  [ -f "$stamp" ] || return 1
  for f in "$@"; do [ "$stamp" -nt "$f" ] || return 1; done
}

step_venv() {
  local stamp="$STAMPS/venv"
  if [ -x "$VENV/bin/python" ] && [ -x "$VENV/bin/polytope-plan" ] && newer_than "$stamp" \
      "$REPO/requirements.txt" "$REPO/requirements-dev.txt" "$REPO/setup.py"; then return; fi
  log "venv: $VENV (system site packages, pinned requirements, polytope_planner editable)"
  [ -x "$VENV/bin/python" ] || /usr/bin/python3 -m venv --system-site-packages "$VENV"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
    -r "$REPO/requirements.txt" -r "$REPO/requirements-dev.txt"
  # build/venv/bin/polytope-plan (README): the checkout's src/ on the venv's path through a .pth
  # file, so it runs without the workspace sourced; a sourced devel space still comes first.
  # --no-build-isolation: the venv's setuptools, which writes no egg-info into src/.
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps \
    --no-build-isolation -e "$REPO"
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
  local stamp="$STAMPS/catkin" deps_file="$STAMPS/catkin.deps"
  local newer deps
  # where CMake would find each optional dependency: a change (the navigation stack installed
  # or sourced after the first set-up) re-runs CMake from a fresh cache, whose find_package
  # results (nav_core_DIR-NOTFOUND) would otherwise stay
  deps="$(optional_deps)"
  if [ ! -f "$deps_file" ] || [ "$deps" != "$(cat "$deps_file")" ]; then
    [ ! -f "$stamp" ] || log "optional dependencies changed (now: $(echo "$deps" | tr '\n' ' '))"
    rm -f "$stamp" "$WS/build/CMakeCache.txt"
  fi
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
  echo "$deps" >"$deps_file"
  touch "$stamp"
}

#: the packages CMakeLists.txt looks for with find_package(... QUIET) or rospack
OPTIONAL_DEPS=(nav_core costmap_2d pluginlib move_base dwa_local_planner map_server
  jsk_recognition_msgs)

optional_deps() {  # one line per optional dependency: the prefix whose <dep>Config.cmake CMake
  # would find first (CMAKE_PREFIX_PATH, then /usr and /opt/ros/noetic), or "none"
  local dep dir found prefixes
  IFS=: read -ra prefixes <<<"${CMAKE_PREFIX_PATH:-}:/usr:/opt/ros/noetic"
  for dep in "${OPTIONAL_DEPS[@]}"; do
    found=none
    for dir in "${prefixes[@]}"; do
      if [ -n "$dir" ] && [ -f "$dir/share/$dep/cmake/${dep}Config.cmake" ]; then
        found="$dir"
        break
      fi
    done
    echo "$dep $found"
  done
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

cmd_polytope_plan() {
  log "polytope-plan: $VENV/bin/polytope-plan --demo without the workspace sourced"
  local out="$BUILD/demo"
  mkdir -p "$out"
  (cd "$BUILD" && env -u PYTHONPATH -u ROS_PACKAGE_PATH -u CMAKE_PREFIX_PATH \
    "$VENV/bin/polytope-plan" --demo --plot "$out/polytope-plan.png" --json "$out/polytope-plan.json")
  [ -s "$out/polytope-plan.png" ] && [ -s "$out/polytope-plan.json" ]
}

# --- the same core under other Pythons --------------------------------------------------------
# Python 3.8 is ROS Noetic's (Ubuntu 20.04), 3.12 Ubuntu 24.04's (ROS 1 from source). Each gets a
# venv of its own (not --system-site-packages: Debian's packages are for its 3.11) with PyPI
# stand-ins of that Ubuntu's apt packages held at their versions, then the pip requirements as the
# README installs them. pyenv's interpreters are used (`pyenv root`/versions/X.Y.*/bin/python),
# or pythonX.Y on PATH; where there is none, the step says so and is skipped.
#
# Debian's pure-Python ROS 1 modules, linked into build/py-ros for the other Pythons: the
# genpy-generated messages of the message tests, and what the nodes import (map_msgs, which needs
# sensor_msgs, for the costmap updates; rospy with rosgraph,
# roslib, rospkg, catkin, catkin_pkg, rosgraph_msgs, roscpp; tf2_ros with tf2_msgs, actionlib).
# tf2_ros's core tf2_py is compiled for Debian's 3.11 only (a module with compiled files is never
# linked): for the other Pythons test/stand_ins/tf2_py, a pure-Python port of it, is linked in
# its place, so that Debian's tf2_ros runs on it (ROS_TF2_STAND_IN, step_ros_links).
ROS_PY_MODULES=(genpy genmsg std_msgs geometry_msgs nav_msgs visualization_msgs actionlib_msgs
  map_msgs sensor_msgs
  rospy rosgraph roslib rospkg catkin catkin_pkg rosgraph_msgs roscpp tf2_ros tf2_msgs actionlib)
ROS_TF2_STAND_IN="$REPO/test/stand_ins/tf2_py"
ROS_PY_LINKS="$BUILD/py-ros"

find_python() {  # VERSION: prints the newest interpreter of that version, or fails
  local want="$1" root="" p
  local cands=()
  if command -v pyenv >/dev/null 2>&1; then root="$(pyenv root 2>/dev/null || true)"; fi
  [ -n "$root" ] || root="${PYENV_ROOT:-$HOME/.pyenv}"
  for p in "$root"/versions/"$want".*/bin/python; do
    [ -x "$p" ] && cands+=("$p")
  done
  if [ ${#cands[@]} -gt 0 ]; then
    mapfile -t cands < <(printf '%s\n' "${cands[@]}" | sort -V -r)
  fi
  p="$(command -v "python$want" 2>/dev/null || true)"
  [ -n "$p" ] && cands+=("$p")
  for p in "${cands[@]}"; do
    if [ "$("$p" -c 'import sys, venv; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" \
        = "$want" ]; then
      echo "$p"
      return 0
    fi
  done
  return 1
}

# The stand-ins must still be at their apt versions after the pip step (nothing upgraded them).
HELD_CHECK='
import sys
from importlib.metadata import version
bad = []
for line in (line for path in sys.argv[1:] for line in open(path)):
    req = line.split("#")[0].strip()
    if "==" in req:
        name, want = req.split("==")
        if version(name) != want:
            bad.append("%s %s (held at %s)" % (name, version(name), want))
if bad:
    sys.exit("upgraded by the pip step: " + ", ".join(bad))
'

step_pyvenv() {  # VERSION INTERPRETER: build/venvXY (idempotent)
  local ver="$1" py="$2" standins build reqs tests pip=""
  local dir="$BUILD/venv${ver//./}" stamp="$STAMPS/venv${ver//./}"
  case "$ver" in  # apt stand-ins (held), apt build tools, the pip step, the test requirements
    3.8)
      standins=tools/python/focal-apt.txt build=tools/python/focal-apt-build.txt
      reqs=requirements-noetic.txt tests=tools/python/test-py38.txt
      pip=20.0.2 ;;  # focal's python3-pip: the README's pip step runs with it
    3.12)
      standins=tools/python/noble-apt.txt build=tools/python/noble-apt-build.txt
      reqs=tools/python/requirements-noble.txt tests=requirements-dev.txt ;;
    *) log "python $ver: no recipe for it here (3.8, 3.12)"; return 1 ;;
  esac
  if [ -x "$dir/bin/python" ] && newer_than "$stamp" "$REPO/$standins" "$REPO/$build" \
      "$REPO/$reqs" "$REPO/$tests"; then return 0; fi
  log "venv: $dir ($("$py" -V 2>&1), $standins held, $reqs)"
  rm -rf "$dir" "$stamp"
  "$py" -m venv "$dir"
  local pyd="$dir/bin/python"
  # the build tools first, so that sdists among the stand-ins (PyYAML 5.3.1) build with them
  "$pyd" -m pip install -q --disable-pip-version-check -r "$REPO/$build"
  "$pyd" -m pip install -q --disable-pip-version-check -r "$REPO/$standins" -r "$REPO/$tests"
  [ -z "$pip" ] || "$pyd" -m pip install -q --disable-pip-version-check "pip==$pip"
  # the README's pip step, as a user runs it (the apt build tools are stand-ins above)
  (cd "$REPO" && "$pyd" -m pip install -q --disable-pip-version-check --no-build-isolation \
    -r "$reqs")
  "$pyd" -c "$HELD_CHECK" "$REPO/$standins" "$REPO/$build"
  # Debian's pure-Python ROS messages and the workspace's, for the message tests (step_ros_links)
  "$pyd" -c 'import site, sys; open(site.getsitepackages()[0] + "/polytope_planner_ros.pth",
    "w").write(sys.argv[1] + "\n")' "$ROS_PY_LINKS"
  touch "$stamp"
}

step_ros_links() {  # VERSION: build/py-ros, links to pure-Python ROS modules only (no compiled
  # files), and the tf2_py stand-in unless VERSION is Debian's own Python (which has the real one)
  local ver="$1" m src
  rm -rf "$ROS_PY_LINKS"
  mkdir -p "$ROS_PY_LINKS"
  for m in "${ROS_PY_MODULES[@]}"; do
    src="/usr/lib/python3/dist-packages/$m"
    [ -d "$src" ] || continue
    if [ -n "$(find -L "$src" \( -name '*.so' -o -name '*.so.*' \) -print -quit)" ]; then
      log "py-ros: $m has compiled files, not linked"
      continue
    fi
    ln -s "$src" "$ROS_PY_LINKS/$m"
  done
  if [ "$ver" != "$(/usr/bin/python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])')" ]
  then
    ln -s "$ROS_TF2_STAND_IN" "$ROS_PY_LINKS/tf2_py"
  fi
  # messages generated in the workspace (jsk_recognition_msgs where Debian lacks it); the package
  # itself comes from PYTHONPATH (cmd_py)
  for src in "$WS"/devel/lib/python3/dist-packages/*; do
    [ -d "$src" ] || continue
    m="$(basename "$src")"
    [ "$m" = polytope_planner ] || [ -e "$ROS_PY_LINKS/$m" ] || ln -s "$src" "$ROS_PY_LINKS/$m"
  done
}

# The node rostests that need no move_base, run again with this package's nodes (map_yaml_publisher,
# poly_map_construct, bspline_path_planner_node) under the other Python: the .test files start
# them with launch-prefix="$(optenv POLYTOPE_PLANNER_NODE_PYTHON)" (empty by default), and each
# Python test checks the nodes' /proc/PID/exe against that variable (test/rostest/node_python.py).
# rostest, its roscore and the test nodes stay on Debian's 3.11. bridge_client_mock.test starts
# no Python node, bridge_move_base.test needs move_base, planner_stress.test is the 60 s form.
NODE_ROSTESTS=(planner_nodes.test planner_bad_input.test planner_own_map.test
  planner_costmap.test planner_stress_short.test bridge_client_node.test)

cmd_py_rostests() {  # VERSION: NODE_ROSTESTS with the nodes under build/venvXY/bin/python
  local ver="$1" t t0 out failed=()
  local pyd="$BUILD/venv${ver//./}/bin/python" results="$BUILD/test_results${ver//./}"
  rm -rf "$results"
  mkdir -p "$results"
  for t in "${NODE_ROSTESTS[@]}"; do
    t0="$SECONDS" out="$results/${t%.test}.log"
    if (ros_env && POLYTOPE_PLANNER_NODE_PYTHON="$pyd" rostest --results-base-dir "$results" \
        polytope_planner "$t" >"$out" 2>&1); then
      log "python $ver: rostest $t passed in $((SECONDS - t0)) s" \
        "($(grep -m1 -o 'TESTS: [0-9]*' "$out" || true))"
    else
      grep -E -A14 '^\[ROSTEST\]' "$out" || tail -40 "$out"
      log "python $ver: rostest $t FAILED (log: $out)"
      failed+=("$t")
    fi
  done
  [ ${#failed[@]} -eq 0 ] || { log "python $ver: rostests failed: ${failed[*]}"; return 1; }
}

cmd_py() {  # VERSION [pytest args]: the unit suite, the CLI demo and the node rostests under that
  # Python
  local ver="$1" py t0="$SECONDS"
  shift
  if ! py="$(find_python "$ver")"; then
    log "python $ver: no interpreter on this machine, skipped"
    return 0
  fi
  step_pyvenv "$ver" "$py"
  step_ros_links "$ver"
  local pyd="$BUILD/venv${ver//./}/bin/python" out="$BUILD/demo${ver//./}" pp="$REPO/src"
  # the devel space's polytope_planner (core + generated msg/srv) first, where it is built
  [ -d "$WS/devel/lib/python3/dist-packages/polytope_planner" ] \
    && pp="$WS/devel/lib/python3/dist-packages:$pp"
  log "python $ver: unit and property tests ($("$pyd" -V 2>&1))"
  (cd "$REPO" && PYTHONPATH="$pp" "$pyd" -m pytest -q -p no:cacheprovider test/unit "$@")
  log "python $ver: CLI demo"
  mkdir -p "$out"
  (cd "$REPO" && PYTHONPATH="$REPO/src" "$pyd" -m polytope_planner.app.cli --demo \
    --plot "$out/demo.png" --json "$out/demo.json")
  [ -s "$out/demo.png" ] && [ -s "$out/demo.json" ]
  log "python $ver: the nodes' rostests, the nodes under $pyd"
  cmd_py_rostests "$ver"
  log "python $ver: venv, unit tests, CLI demo and node rostests passed in $((SECONDS - t0)) s"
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
  cmd_polytope_plan
  local v
  for v in ${DEV_PYTHONS-3.8 3.12}; do cmd_py "$v"; done
  log "all tests passed"
}

case "${1:-}" in
  setup) setup ;;
  demo) cmd_demo ;;
  test) cmd_test ;;
  lint) setup; ros_env; cmd_lint ;;
  unit) setup; shift; cmd_unit "$@" ;;
  rostest) setup; cmd_rostest ;;
  py38) setup; shift; cmd_py 3.8 "$@" ;;
  py312) setup; shift; cmd_py 3.12 "$@" ;;
  fuzz) setup; FUZZ_EXAMPLES="${FUZZ_EXAMPLES:-10000}" HYPOTHESIS_PROFILE=long cmd_unit -k fuzz \
    --hypothesis-show-statistics ;;
  bench) setup; "$VENV/bin/python" "$REPO/benchmark/run_benchmark.py" ;;
  stress)
    setup; ros_env
    rostest polytope_planner planner_stress.test report:="$BUILD/stress.json"
    cat "$BUILD/stress.json" ;;
  env) echo "source $WS/devel/setup.bash; export PATH=$VENV/bin:/usr/bin:\$PATH" ;;
  deps) optional_deps ;;
  *) sed -n '2,20p' "$0"; exit 2 ;;
esac
