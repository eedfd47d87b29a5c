#!/usr/bin/env bash
# Regenerate doc/rviz_demo.png: demo.launch with rviz under a virtual screen, a goal sent as
# rviz's "2D Nav Goal" would send it, then a screenshot of the whole screen.
#
#   tools/rviz_screenshot.sh [OUTPUT.png]
#
# Needs (installed here if missing): rviz, xvfb, imagemagick (Debian packages).
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="${1:-$REPO/doc/rviz_demo.png}"
"$REPO/tools/dev.sh" setup
for p in rviz xvfb imagemagick; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="${missing:-} $p"
done
if [ -n "${missing:-}" ]; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
fi
set +u
eval "$("$REPO/tools/dev.sh" env)"
set -u
export ROS_HOME="$REPO/build/ros_home"
DISPLAY_NUM=:97
Xvfb "$DISPLAY_NUM" -screen 0 1200x800x24 >/dev/null 2>&1 &
XVFB=$!
export DISPLAY="$DISPLAY_NUM"
export ROS_MASTER_URI=http://localhost:11397
roslaunch -p 11397 polytope_planner demo.launch rviz:=true robot_x:=0.6 robot_y:=3.6 \
  >"$REPO/build/rviz_demo.log" 2>&1 &
LAUNCH=$!
cleanup() { kill "$LAUNCH" 2>/dev/null || true; sleep 2; kill "$XVFB" 2>/dev/null || true; }
trap cleanup EXIT
python3 - <<'EOF'
import math, time
import rospy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from polytope_planner.srv import PlanPath
rospy.init_node("rviz_screenshot_goal")
rospy.wait_for_service("/bspline_path_planner_node/plan_path", 60)
got = []
rospy.Subscriber("/bspline_path_planner_node/plan", Path, lambda m: got.append(m) if m.poses else None)
pub = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
goal = PoseStamped()
goal.header.frame_id = "map"
goal.pose.position.x, goal.pose.position.y = 9.3, 6.8
goal.pose.orientation.z, goal.pose.orientation.w = math.sin(0.78), math.cos(0.78)
end = time.time() + 60
while not got and time.time() < end:
    goal.header.stamp = rospy.Time.now()
    pub.publish(goal)
    time.sleep(1.0)
assert got, "no plan published"
EOF
sleep 6  # let rviz render the latched topics
mkdir -p "$(dirname "$OUT")"
import -window root "$OUT"
echo "wrote $OUT"
