# Source this file (". ros2_ws/env.sh") to get a shell that runs the grstab nodes from this checkout.
# It activates the project venv (ROS 2 Jazzy from PyPI wheels) and overlays the colcon workspace.
_grstab_ws="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
_grstab_root="$(dirname "$_grstab_ws")"
export VIRTUAL_ENV="$_grstab_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export LD_LIBRARY_PATH="$VIRTUAL_ENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
if [ -f "$_grstab_ws/install/local_setup.sh" ]; then
  COLCON_CURRENT_PREFIX="$_grstab_ws/install" . "$_grstab_ws/install/local_setup.sh"
fi
unset _grstab_ws _grstab_root
