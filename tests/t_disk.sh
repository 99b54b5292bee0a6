# t_disk.sh -- `hexbl disk`: answers, printed triangulations, lists (paper 3.2-3.3).
. tests/sh_harness.sh

# check_valences NAME SEQ [ARGS]: realizable; the triangle lines have T = first-line T and
# boundary vertex i appears in exactly n_i triangles (the caller's order). Sets LAST_T.
check_valences() {
  name=$1; seq=$2; shift 2
  "$HEXBL" disk "$seq" "$@" >"$T_TMP/out" 2>"$T_TMP/err"; rc=$?
  [ "$rc" -eq 0 ] || { bad "$name: exit $rc"; return; }
  first=$(head -n 1 "$T_TMP/out")
  t=$(echo "$first" | sed -n 's/^realizable T=\([0-9][0-9]*\)$/\1/p')
  [ -n "$t" ] || { bad "$name: first line '$first'"; return; }
  lines=$(($(wc -l <"$T_TMP/out") - 1))
  [ "$lines" -eq "$t" ] || { bad "$name: $lines triangle lines, T=$t"; return; }
  res=$(tail -n +2 "$T_TMP/out" | awk -v seq="$seq" '
    BEGIN { m = split(seq, n, ",") }
    NF != 3 { print "bad line: " $0; exit }
    { for (k = 1; k <= 3; k++) c[$k]++ }
    END { for (i = 0; i < m; i++) if (c[i] + 0 != n[i + 1]) { print "vertex " i " in " c[i] + 0 " triangles, want " n[i + 1]; exit } }')
  [ -z "$res" ] && ok || bad "$name: $res"
  LAST_T=$t
}

expect_line() { # expect_line NAME WANT -- command...
  name=$1; want=$2; shift 3
  got=$("$@" 2>"$T_TMP/err" | head -n 1)
  [ "$got" = "$want" ] && ok || bad "$name: got '$got', want '$want'"
}

# Paper cases (Fig. 5, Fig. 4, section 3.3)
expect_line "pyramid apex" "not realizable" -- "$HEXBL" disk 1,1,1,1
expect_line "1,2,2,2" "not realizable" -- "$HEXBL" disk 1,2,2,2
expect_line "1,2,1,2,2" "not realizable" -- "$HEXBL" disk 1,2,1,2,2
expect_rc 0 "not realizable exits 0" -- "$HEXBL" disk 1,2,2,2
check_valences "1,3,2,3" 1,3,2,3
check_valences "1,2,1,2" 1,2,1,2
check_valences "2,2,2,2" 2,2,2,2
check_valences "1,3,1,2,2" 1,3,1,2,2
check_valences "rotated 3,1,3,2" 3,1,3,2
check_valences "reflected 3,2,3,1" 3,2,3,1

# (3,3,3): T >= 7 by counting (each boundary-edge triangle holds two boundary vertices),
# and 9, 11 by subdividing the inner triangle; --w chooses among them.
check_valences "3,3,3 --w 0" 3,3,3 --w 0
[ "$LAST_T" = 7 ] && ok || bad "3,3,3 fewest: T=$LAST_T, want 7"
check_valences "3,3,3 --w 11" 3,3,3 --w 11
[ "$LAST_T" = 11 ] && ok || bad "3,3,3 --w 11: T=$LAST_T"

# Beyond the tables: the all-2 wheel has T = m; #(n_i = 2) = m - 1 is never realizable.
check_valences "wheel 11" 2,2,2,2,2,2,2,2,2,2,2
[ "$LAST_T" = 11 ] && ok || bad "wheel of 11: T=$LAST_T"
expect_line "ten 2s and a 3" "not realizable" -- "$HEXBL" disk 2,2,2,2,2,2,2,2,2,2,3
# by hand: ears 0 and 2 leave (2,3,3,3,3,3,3,3,2) on 9 vertices, two 2s != 8
check_valences "m=10 with ears" 1,4,1,4,3,3,3,3,3,3
check_valences "all 3s, m=12" 3,3,3,3,3,3,3,3,3,3,3,3
# 7,1,3,3: the ear leaves (6,2,3); 7,1,3,2 leaves (6,2,2), two 2s on a triangle: no
check_valences "valence 7 at m=4" 7,1,3,3
expect_line "7,1,3,2" "not realizable" -- "$HEXBL" disk 7,1,3,2

# Lists: the tables and Proposition 1 agree for every M; entries are smallest rotations.
for M in 3 4 5 6 7 8; do
  "$HEXBL" disk --list $M >"$T_TMP/tab" 2>"$T_TMP/err" || bad "--list $M failed"
  "$HEXBL" disk --list $M --prop1 >"$T_TMP/p1" 2>"$T_TMP/err" || bad "--list $M --prop1 failed"
  if [ -s "$T_TMP/tab" ] && cmp -s "$T_TMP/tab" "$T_TMP/p1"; then ok; else bad "--list $M differs from --prop1"; fi
  res=$(awk -F, -v M=$M '
    NF != M { print "wrong size: " $0; exit }
    { for (r = 1; r < M; r++) { s = ""; t = "";
        for (i = 0; i < M; i++) { s = s sprintf("%d", $(1 + (i + r) % M)); t = t sprintf("%d", $(1 + i)) }
        if (s < t) { print "not smallest rotation: " $0; exit } } }' "$T_TMP/tab")
  [ -z "$res" ] && ok || bad "--list $M: $res"
done
"$HEXBL" disk --list 4 >"$T_TMP/l4"
grep -qx "1,3,2,3" "$T_TMP/l4" && grep -qx "2,2,2,2" "$T_TMP/l4" && grep -qx "1,2,1,2" "$T_TMP/l4" && ok || bad "--list 4 misses a paper case"
grep -qx "1,1,1,1" "$T_TMP/l4" || grep -qx "1,2,2,2" "$T_TMP/l4" && bad "--list 4 holds a paper non-case" || ok
"$HEXBL" disk --list 10 --prop1 >"$T_TMP/l10" && [ -s "$T_TMP/l10" ] && ok || bad "--list 10 --prop1"

# Usage errors
expect_rc 1 "no argument" -- "$HEXBL" disk
expect_rc 1 "two vertices" -- "$HEXBL" disk 1,1
expect_rc 1 "bad number" -- "$HEXBL" disk 1,x,2
expect_rc 1 "negative" -- "$HEXBL" disk 2,-2,2
expect_rc 1 "--list 2" -- "$HEXBL" disk --list 2
expect_rc 1 "--list 9 without --prop1" -- "$HEXBL" disk --list 9
expect_rc 1 "--w without value" -- "$HEXBL" disk 2,2,2 --w
expect_rc 1 "--w not a number" -- "$HEXBL" disk 2,2,2 --w abc
expect_rc 0 "--help" -- "$HEXBL" disk --help

done_tests
