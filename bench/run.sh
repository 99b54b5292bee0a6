#!/bin/sh
# make bench: run every bench/bench_*.sh with the optimised build directory as $1.
# Benchmarks report numbers (TSV-like rows); they are not tests and never fail the build
# on timing. A benchmark that needs ../shared says so and skips when it is absent.
B=${1:-build/bench}
echo "# hexbl bench: $(git describe --always --dirty 2>/dev/null || echo unknown)," \
     "$(${CC:-cc} --version 2>/dev/null | head -n 1), $(uname -m)," \
     "$(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | sed 's/.*: //')"
for s in bench/bench_*.sh; do
  [ -f "$s" ] || continue
  echo "## $s"
  sh "$s" "$B" || echo "bench $s exited with status $?"
done
