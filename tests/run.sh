#!/bin/sh
# Run every test program build/.../tests/t_* and every tests/t_*.sh script, print each
# one's output, and end with the totals "N passed, N failed". Exit 1 on any failure.
# Usage: sh tests/run.sh BUILD_DIR
B=${1:-build}
HEXBL="$B/hexbl"; export HEXBL
pass=0; fail=0; skip=0; broken=0
out=$(mktemp "${TMPDIR:-/tmp}/hexbl-run-XXXXXX") || exit 1
trap 'rm -f "$out"' EXIT
for t in "$B"/tests/t_* tests/t_*.sh; do
  [ -f "$t" ] || continue
  case "$t" in *.d) continue ;; esac
  echo "== $t"
  case "$t" in
    *.sh) sh "$t" >"$out" 2>&1; rc=$? ;;
    *)    "$t" >"$out" 2>&1; rc=$? ;;
  esac
  cat "$out"
  last=$(tail -n 1 "$out")
  p=$(echo "$last" | sed -n 's/^\([0-9][0-9]*\) passed, \([0-9][0-9]*\) failed$/\1/p')
  f=$(echo "$last" | sed -n 's/^\([0-9][0-9]*\) passed, \([0-9][0-9]*\) failed$/\2/p')
  s=$(sed -n 's/^\([0-9][0-9]*\) skipped$/\1/p' "$out" | tail -n 1)
  if [ -z "$p" ]; then
    echo "BROKEN $t: exit $rc without a summary line"; broken=$((broken + 1)); continue
  fi
  if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then
    echo "BROKEN $t: exit $rc with 0 failures"; broken=$((broken + 1))
  fi
  pass=$((pass + p)); fail=$((fail + f)); skip=$((skip + ${s:-0}))
done
fail=$((fail + broken))
echo "=="
[ "$skip" -gt 0 ] && echo "$skip skipped"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
