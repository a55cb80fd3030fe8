#!/usr/bin/env bash
# scripts/run refuses bad WORKERS, DOMAIN, CONFIG and arguments with exit 2 and a message naming
# the variable, before it installs or builds anything (WORKERS=0 once started no worker and the
# submission waited for ever).
set -u
run="$1/scripts/run"
fail=0
check() {  # check EXPECTED_TEXT ENV... -- ARGS...
  local expect="$1"; shift
  local envs=()
  while [[ $# -gt 0 && "$1" != "--" ]]; do envs+=("$1"); shift; done
  shift
  local out code
  out=$(env "${envs[@]}" bash "$run" "$@" 2>&1 </dev/null); code=$?
  if [[ $code -ne 2 || "$out" != *"$expect"* ]]; then
    echo "FAIL: ${envs[*]} $* -> exit $code: $out"; fail=1
  else
    echo "ok: ${envs[*]} $* -> exit 2: $out"
  fi
}
for w in 0 abc -1 1e3 1000 ../x ""x; do check "WORKERS must be" "WORKERS=$w" --; done
for d in 231 x ../1 -1 1.5; do check "DOMAIN must be" "DOMAIN=$d" --; done
check "is not a file" "CONFIG=/nonexistent/paper.json" --
check "is not a file" "CONFIG=/tmp" --
check "unknown argument" "X=1" -- --twice
exit $fail
