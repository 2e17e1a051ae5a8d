#!/usr/bin/env bash
# Runs the test suite: starts franky-sim headless on loopback for the FrankyArm tests, then pytest.
set -uo pipefail
cd "$(dirname "$0")/.."
export PYTHONUNBUFFERED=1
sim_pid=""
if command -v franky-sim >/dev/null 2>&1; then
  MUJOCO_GL=egl franky-sim --simulator mujoco --hostname 127.0.0.1 >/tmp/racer_franky_sim.log 2>&1 &
  sim_pid=$!
  for _ in $(seq 1 60); do
    if python - <<'PY' 2>/dev/null; then break; fi
import socket; s = socket.create_connection(("127.0.0.1", 1337), timeout=0.5); s.close()
PY
    sleep 0.5
  done
  export RACER_FRANKY_SIM=127.0.0.1
fi
python -m pytest -m "not slow" "$@"
rc=$?
if [[ -n "$sim_pid" ]]; then kill "$sim_pid" 2>/dev/null; wait "$sim_pid" 2>/dev/null; fi
# pytest exits 5 when it collected no test: that is a failure here, not a pass.
exit $rc
