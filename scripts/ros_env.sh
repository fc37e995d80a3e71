# Sourced by the scripts: keep every ROS process on this machine, on a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  # Valid domain ids are 0..101 with the default port mapping; spread runs by PID.
  export ROS_DOMAIN_ID=$(( ($$ % 90) + 10 ))
fi
# The interface packages scripts/bootstrap.sh built (cpt_predictor_msgs, autoware_perception_msgs;
# one merged install space): on the paths, so `from cpt_predictor_msgs.msg import ...` works in the
# venv's rclpy processes. Nothing happens if it was not built. (Equivalent to sourcing its
# setup.bash, without colcon's chaining of prefixes and its empty LD_LIBRARY_PATH entry.)
_cpt_venv="${CPT_VENV:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/.venv}"
_cpt_iface="$_cpt_venv/ros_interfaces/install"
if [ -d "$_cpt_iface/lib" ]; then
  _cpt_site=$(ls -d "$_cpt_iface"/lib/python3*/site-packages 2>/dev/null | head -n 1)
  case ":${PYTHONPATH:-}:" in *":$_cpt_site:"*) ;; *) export PYTHONPATH="$_cpt_site${PYTHONPATH:+:$PYTHONPATH}" ;; esac
  case ":${LD_LIBRARY_PATH:-}:" in *":$_cpt_iface/lib:"*) ;;
    *) export LD_LIBRARY_PATH="$_cpt_iface/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" ;; esac
  case ":${AMENT_PREFIX_PATH:-}:" in *":$_cpt_iface:"*) ;;
    *) export AMENT_PREFIX_PATH="$_cpt_iface:${AMENT_PREFIX_PATH:-$_cpt_venv}" ;; esac  # the venv: ROS's prefix
  unset _cpt_site
fi
# The venv is a ROS prefix too (the registry's packages, the vendored launch library, cpt_predictor
# itself: scripts/bootstrap.sh links it in), for ament_index lookups such as $(find-pkg-share ...).
case ":${AMENT_PREFIX_PATH:-}:" in *":$_cpt_venv:"*) ;;
  *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$_cpt_venv" ;; esac
unset _cpt_iface _cpt_venv
