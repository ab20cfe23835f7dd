#!/usr/bin/env bash
# Run the tests while two CPU-bound processes load the machine: a test that fails only because the
# machine is busy asserts wall-clock time, which belongs in a benchmark (issue 14).
#
#   bash scripts/test_under_load.sh                      # the whole suite, as CI runs it
#   bash scripts/test_under_load.sh -q tests/faults      # any pytest arguments instead
#
# Prints the load average before and after and pytest's own summary; exits with pytest's code.
set -euo pipefail
cd "$(dirname "$0")/.."
loaders=()
stop_load() { for pid in "${loaders[@]}"; do kill "$pid" 2>/dev/null || true; done; }
trap stop_load EXIT INT TERM
for _ in 1 2; do
    python3 -c "while True: pass" &
    loaders+=("$!")
done
echo "test_under_load: two CPU-bound processes (pids ${loaders[*]}); load average $(cut -d' ' -f1-3 /proc/loadavg)"
start=$(date +%s)
set +e
python3 -m pytest -p no:cacheprovider "${@:--q}"
code=$?
set -e
echo "test_under_load: pytest exit $code after $(( $(date +%s) - start )) s; load average $(cut -d' ' -f1-3 /proc/loadavg)"
exit "$code"
