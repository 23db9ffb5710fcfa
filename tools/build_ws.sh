#!/usr/bin/env bash
# colcon-build the ROS 2 workspace (ros2_ws/) against the venv's ROS 2 Jazzy.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
# shellcheck source=/dev/null
set +u; . "$root/ros2_ws/env.sh"; set -u
cd "$root/ros2_ws"
colcon --log-base log build --base-paths src --symlink-install \
  --event-handlers console_cohesion- status- \
  --cmake-args -DPython3_EXECUTABLE="$VIRTUAL_ENV/bin/python" -DBUILD_TESTING=OFF
