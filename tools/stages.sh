# Sourced by the experiment scripts in tools/: resumable stages with markers and logs.
# The caller exports $log (one log per stage) and $markers (one file per finished stage), then
# `export -f stage side_by_side` so that stage lists run by side_by_side see them.

# stage NAME COMMAND...: run COMMAND unless NAME finished before; its output goes to $log/NAME.log.
# COMMAND runs in its own `bash -e` (a function called inside `||` would ignore -e and go on).
stage() {
  local name=$1; shift
  if [[ -e $markers/$name ]]; then echo "$(date +%T) $name: done before"; return 0; fi
  echo "$(date +%T) $name ..."
  local t0=$SECONDS
  bash -euo pipefail -c '"$@"' _ "$@" >>"$log/$name.log" 2>&1 \
    || { echo "$(date +%T) $name FAILED: see $log/$name.log" >&2; return 1; }
  echo "$(( (SECONDS - t0) / 60 )) min" >"$markers/$name"
  echo "$(date +%T) $name: $(( (SECONDS - t0) / 60 )) min"
}

# Two stage lists side by side, one per core; waits for both, fails if either failed.
side_by_side() {
  local a b rc=0
  bash -euo pipefail -c "$1" & a=$!
  bash -euo pipefail -c "$2" & b=$!
  wait $a || rc=1
  wait $b || rc=1
  return $rc
}
