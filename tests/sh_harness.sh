# Sourced by tests/t_*.sh: tiny shell harness with the same summary line as test.h.
# $HEXBL is the binary under test (set by tests/run.sh).
: "${HEXBL:=build/hexbl}"
T_PASS=0; T_FAIL=0; T_SKIP=0
T_TMP=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-sh-XXXXXX") || exit 1
trap 'rm -rf "$T_TMP"' EXIT
ok()   { T_PASS=$((T_PASS + 1)); }
bad()  { T_FAIL=$((T_FAIL + 1)); echo "FAIL $*"; }
skip() { T_SKIP=$((T_SKIP + 1)); echo "SKIP $*"; }
# expect_rc CODE NAME -- command...: run, compare exit code
expect_rc() {
  want=$1; name=$2; shift 3
  "$@" >"$T_TMP/out" 2>"$T_TMP/err"; rc=$?
  if [ "$rc" -eq "$want" ]; then ok; else bad "$name: exit $rc, expected $want ($(head -c 300 "$T_TMP/err"))"; fi
}
done_tests() {
  [ "$T_SKIP" -gt 0 ] && echo "$T_SKIP skipped"
  echo "$T_PASS passed, $T_FAIL failed"
  [ "$T_FAIL" -eq 0 ]
}
