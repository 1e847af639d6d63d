#!/usr/bin/env bash
# The test suite on a busy machine: the README's test command RUNS times in a row (default 3)
# while two `streamplace demo` loops run beside it the whole time (each demo in a fresh
# folder). Prints the load average around each run and each run's closing line; exits non-zero
# if any run failed. Usage: bash tools/suite_under_load.sh [RUNS]
set -euo pipefail
case "${1:-}" in
  -h | --help) sed -n '2,5s/^# \{0,1\}//p' "$0"; exit 0 ;;
esac
runs="${1:-3}"
if ! [[ "$runs" =~ ^[1-9][0-9]*$ ]]; then
  echo "suite_under_load.sh: RUNS must be a positive number, got '$runs'" >&2
  exit 2
fi
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
: >"$work/demos.txt"
set -m  # each background loop in a process group of its own, so that it ends whole

demo_loop() {
  local k=0
  while :; do
    k=$((k + 1))
    if streamplace demo --workdir "$work/demo-$1-$k" >"$work/demo-$1.log" 2>&1; then
      echo "demo $1 #$k: exit 0" >>"$work/demos.txt"
    else
      echo "demo $1 #$k: exit $?" >>"$work/demos.txt"
    fi
    rm -rf "$work/demo-$1-$k"
  done
}

demo_loop a & loop_a=$!
demo_loop b & loop_b=$!
trap 'kill -- -"$loop_a" -"$loop_b" 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$work"' EXIT

failed=0
for run in $(seq "$runs"); do
  echo "run $run: $(uptime)"
  start=$(date +%s)
  if python3 -m pytest -q -p no:cacheprovider >"$work/suite-$run.log" 2>&1; then code=0; else code=$?; failed=1; fi
  echo "run $run: exit $code in $(( $(date +%s) - start )) s: $(tail -n 1 "$work/suite-$run.log")"
  if [ "$code" -ne 0 ]; then grep -E "^(FAILED|ERROR)" "$work/suite-$run.log" || true; fi
  echo "run $run: $(uptime)"
done
finished=$(grep -c 'exit 0$' "$work/demos.txt" || true)
broken=$(grep -vc 'exit 0$' "$work/demos.txt" || true)
echo "demos beside the suite: $finished finished, $broken failed (the one running at the end is not counted)"
exit "$failed"
