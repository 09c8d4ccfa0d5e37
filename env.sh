# Source this from bash to use the workspace by hand:  source env.sh
# It activates the venv (ROS 2 Jazzy from PyPI), points the ament index at the
# venv's ROS prefix, and overlays this workspace's install/ once it is built.
_bt_root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [ ! -x "$_bt_root/.venv/bin/python" ]; then
  echo "env.sh: no $_bt_root/.venv yet; run 'make setup' (or 'make demo') first" >&2
  return 1 2>/dev/null || exit 1
fi
. "$_bt_root/.venv/bin/activate"
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$_bt_root/.venv:"*) ;;
  *) export AMENT_PREFIX_PATH="$_bt_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
case ":${CMAKE_PREFIX_PATH:-}:" in
  *":$_bt_root/.venv:"*) ;;
  *) export CMAKE_PREFIX_PATH="$_bt_root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;;
esac
if [ -f "$_bt_root/install/setup.bash" ]; then
  . "$_bt_root/install/setup.bash"
  # There is no ros2cli on PyPI: put the package's executables on PATH instead,
  # so `throw_sim` does what `ros2 run ball_throw throw_sim` does.
  case ":$PATH:" in
    *":$_bt_root/install/ball_throw/lib/ball_throw:"*) ;;
    *) export PATH="$_bt_root/install/ball_throw/lib/ball_throw:$PATH" ;;
  esac
fi
unset _bt_root
