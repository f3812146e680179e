#!/usr/bin/env bash
# Probe: the hostile-stream test (test/test_node_robustness.py -k hostile) of two checkouts in turns,
# PAIRS times, each run beside one busy loop (a loaded machine), one summary line a run: forecasts of the
# 600 valid frames, the fewest in any two seconds, per second, how far behind its schedule the stream's
# source fell (max, then per two seconds, ms), the node's forecast latency p50/p95 (ms). Where a node
# writes /tmp/gcstats_PID.txt (an instrumented copy: collection callbacks in nodes/common.py, see
# docs/notebook/2026-12-21-ci-stall.md), its line follows.
#
#   bash docs/notebook/probes/hostile_pairs.sh BEFORE_CHECKOUT AFTER_CHECKOUT [PAIRS]
#
# Each checkout needs .venv (a link to the main one will do).
set -u
pairs=${3:-3}
rm -f /tmp/gcstats_*
for _ in $(seq "$pairs"); do for tree in "$1" "$2"; do
  timeout 45 python3 -c "while True: pass" & busy=$!; sleep 0.3
  (cd "$tree" && PYTHONPATH="$tree" timeout 300 .venv/bin/python -m pytest -q -s test/test_node_robustness.py \
      -k hostile -p no:cacheprovider 2>&1) | grep -E "^hostile stream" | TREE="$tree" python3 -c "
import ast, os, re, sys
line = sys.stdin.read()
count, per = re.search(r'(\d+) forecasts.*?per second of the stream (\[[^\]]*\])', line).groups()
per = ast.literal_eval(per)
source = re.search(r'at most (\d+) ms behind its schedule \(per two seconds (\[[^\]]*\])', line).groups()
latency = re.search(r\"'latency_p50_ms': '([\d.]+)', 'latency_p95_ms': '([\d.]+)'\", line).groups()
print(os.environ['TREE'], count, 'min2s', min(per[i] + per[i + 1] for i in range(0, 12, 2)), per,
      'src', *source, 'lat', latency)"
  kill "$busy" 2>/dev/null; wait "$busy" 2>/dev/null; sleep 1
  for f in /tmp/gcstats_*; do [ -f "$f" ] && echo "   gc $(cat "$f")"; rm -f "$f"; done
done; done
