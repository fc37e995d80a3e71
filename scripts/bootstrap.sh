#!/usr/bin/env bash
# Create .venv, install cpt_predictor with its pinned dependencies (requirements.txt) and ROS 2's
# launch library (vendored, third_party/ros2_launch*, pure Python), and build the workspace's ROS
# interface packages (msgs/cpt_predictor_msgs, third_party/autoware_perception_msgs,
# third_party/composition_interfaces) with colcon into .venv/ros_interfaces/install
# (scripts/ros_env.sh puts it on the paths).
# Idempotent, in two steps with a stamp each: the pip step re-runs only when requirements.txt,
# setup.py or a vendored launch package changed; the interface build only when that, a file under
# msgs/ or third_party/, or the fix-up script changed (or its install space is gone).  The stamps
# hash the source files only (git's: tracked or not ignored), never what pip writes into the vendored
# packages' directories (build/, *.egg-info/, git-ignored): else every later run would rebuild.
# Every run (cheap) links the package into the venv's ament prefix as colcon --symlink-install
# would (share/cpt_predictor/{config,launch,schema} -> the checkout's, lib/cpt_predictor/ -> the
# entry points), so $(find-pkg-share cpt_predictor) and launch_ros's <node pkg="cpt_predictor">
# work in the venv (cpt-predictor launch).
# Usage: bash scripts/bootstrap.sh        (prints the venv's python path on the last line)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv="${CPT_VENV:-$root/.venv}"
python="${PYTHON:-python3}"
stamp="$venv/.cpt_bootstrap_stamp"
# The vendored launch packages (pure Python, installed by pip below).
launch_pkgs=(third_party/ros2_launch/launch third_party/ros2_launch/launch_xml third_party/ros2_launch/launch_yaml
             third_party/ros2_launch_ros/launch_ros)
# The source files under the given directories, NUL-separated and sorted (run in $root): git's tracked
# and untracked-but-not-ignored files; outside a git checkout, every file but the generated ones.
source_files() {
  if git -C "$root" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    git ls-files -z --cached --others --exclude-standard -- "$@" \
      | while IFS= read -r -d '' f; do if [ -f "$f" ]; then printf '%s\0' "$f"; fi; done | sort -z
  else
    find "$@" \( -name build -o -name '*.egg-info' -o -name __pycache__ \) -prune -o -type f -print0 | sort -z
  fi
}
want=$(
  cd "$root"
  { cat requirements.txt setup.py; source_files "${launch_pkgs[@]}" | xargs -0 sha256sum; } \
    | sha256sum | cut -d' ' -f1
)
# The interface packages: colcon workspace, its inputs, its stamp (inside the install space, so
# removing the install space forces a rebuild).
ws="$venv/ros_interfaces"
iface_stamp="$ws/install/.cpt_interfaces_stamp"
iface_want=$(
  cd "$root"
  { echo "$want"; source_files msgs third_party scripts/fix_rosidl_py_exports.py | xargs -0 sha256sum; } \
    | sha256sum | cut -d' ' -f1
)

log="$venv/bootstrap.log"
did=
fail() {
  echo "bootstrap: $1 failed; the last lines of $log:" >&2
  tail -n 30 "$log" >&2
  exit 1
}

if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$venv/bin/python" ]; then
  :
else
  echo "bootstrap: creating $venv and installing pinned dependencies (about two minutes)..." >&2
  if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
  fi
  : >"$log"
  pip_install() {
    "$venv/bin/python" -m pip install --disable-pip-version-check "$@" >>"$log" 2>&1 || fail "'pip install $*'"
  }
  pip_install -r "$root/requirements.txt"
  pip_install --no-deps -e "$root"
  # ROS 2's launch library (Jazzy), vendored: pure Python, no dependency beyond requirements.txt
  started=$SECONDS
  pip_install --no-deps --no-build-isolation "${launch_pkgs[@]/#/$root/}"
  echo "bootstrap: launch library installed in $((SECONDS - started)) s" >&2
  # compile the utility solver's kernels once (numba caches them under cpt_predictor/utility/__pycache__):
  # both specialisations, the paper model's and the interactive model's (per-step bounds); and the
  # mode forecast's roll-out (cpt_predictor/forecast/__pycache__)
  "$venv/bin/python" -c "from cpt_predictor.utility.solver import warm_up; warm_up()
from cpt_predictor.forecast import driver_model; driver_model.warm_up()
from cpt_predictor.model.model_file import default_model_path, load_model, paper_model_path
from cpt_predictor.pair.pair_model import warm_up_prediction
for path in (default_model_path(), paper_model_path()):
    warm_up_prediction(load_model(path))" >>"$log" 2>&1 \
    || fail "compiling the solver kernels"
  echo "$want" > "$stamp"
  did=1
fi

if [ ! -f "$iface_stamp" ] || [ "$(cat "$iface_stamp")" != "$iface_want" ]; then
  for tool in cmake c++ make; do
    command -v "$tool" >/dev/null || { echo "bootstrap: '$tool' not found; the interface packages need cmake and a C/C++ compiler (e.g. apt-get install cmake g++ make)" >&2; exit 1; }
  done
  echo "bootstrap: building the interface packages (cpt_predictor_msgs, autoware_perception_msgs, composition_interfaces; about two minutes)..." >&2
  echo "--- interface packages $(date -u +%FT%TZ)" >>"$log"
  # The registry's message wheels were built under /opt/python/cp311-cp311 and their exported
  # rosidl Python targets name that Python's and numpy's include directories, which do not exist
  # here: CMake then refuses to configure any package that depends on those messages. Rewrite
  # them to this venv's (only where such a missing path is present; see the script's docstring).
  "$venv/bin/python" "$root/scripts/fix_rosidl_py_exports.py" "$venv" >>"$log" 2>&1 || fail "fixing the rosidl exports"
  rm -f "$iface_stamp"
  # The venv is the ROS prefix: the ament/rosidl CMake config files are under $venv/share.
  # --base-paths: only the interface packages (not the top-level ament_python cpt_predictor).
  (
    cd "$root"
    export VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv"
    started=$SECONDS
    "$venv/bin/colcon" --log-base "$ws/log" build --merge-install \
      --base-paths msgs third_party --build-base "$ws/build" --install-base "$ws/install" \
      --event-handlers console_direct- console_cohesion+ summary+ \
      --cmake-args -DBUILD_TESTING=OFF "-DPython3_EXECUTABLE=$venv/bin/python" >>"$log" 2>&1 || exit 1
    echo "bootstrap: interface packages built in $((SECONDS - started)) s" >&2
  ) || fail "colcon build of the interface packages"
  echo "$iface_want" > "$iface_stamp"
  did=1
fi
# cpt_predictor in the venv's ament prefix, linked to this checkout (see the header)
share="$venv/share/cpt_predictor"
mkdir -p "$venv/share/ament_index/resource_index/packages" "$share" "$venv/lib/cpt_predictor"
: >"$venv/share/ament_index/resource_index/packages/cpt_predictor"
for d in config launch schema package.xml; do ln -sfn "$root/$d" "$share/$d"; done
for exe in cpt_predictor_node cpt-predictor; do ln -sfn "$venv/bin/$exe" "$venv/lib/cpt_predictor/$exe"; done

if [ -n "$did" ]; then
  echo "bootstrap: done" >&2
fi
echo "$venv/bin/python"
