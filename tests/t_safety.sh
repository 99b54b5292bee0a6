#!/bin/sh
# t_safety.sh -- issue 15 through the binary: never destroy a user's file (outputs that are
# the input or each other refused before any work, all outputs or none, short temporary
# names), refuse what cannot be read or meshed, option values checked before the mesh is
# read. Every case checks the exit code, the message, that the input bytes are unchanged
# and that no file is left behind.
. tests/sh_harness.sh
P=tests/data/tiny_schneiders_pyramid_64q.msh
T=$T_TMP
H=$(cd "$(dirname "$HEXBL")" && pwd)/$(basename "$HEXBL") # usable after a cd

# files of folder $1 other than the ones named after it (a leftover temporary, say)
leftovers() {
  d=$1; shift
  ls -A "$d" | while read -r f; do
    keep=0
    for k in "$@"; do [ "$f" = "$k" ] && keep=1; done
    [ "$keep" -eq 1 ] || echo "$f"
  done
}
# unchanged NAME FILE: FILE still has the bytes of $P
unchanged() {
  cmp -s "$P" "$2" && ok || bad "$1: the input was changed"
}

# ---- 1. an output that is the input, or two outputs that are one file: exit 1 first
W=$T/w; mkdir "$W"
cp "$P" "$W/in.msh"
ln -s in.msh "$W/link.msh"
ln "$W/in.msh" "$W/hard.msh"
for args in "-o $W/in.msh" "-o $W/./in.msh" "-o $W/link.msh" "-o $W/hard.msh" \
            "-o $W/out.msh --inner $W/in.msh" "-o $W/out.msh --report $W/link.msh" \
            "-o $W/out.msh --inner $W/./out.msh" "-o $W/out.msh --report $W/out.msh" \
            "-o $W/out.msh --inner $W/i.msh --report $W/./i.msh"; do
  # shellcheck disable=SC2086
  expect_rc 1 "main job $args" -- "$HEXBL" "$W/in.msh" $args
  n=$(grep -c '^error: ' "$T/err")
  [ "$n" -eq 1 ] && grep -q 'is the input file\|are one file' "$T/err" && ok || bad "main job $args: message: $(cat "$T/err")"
  grep -q '^Info    : ' "$T/err" && bad "main job $args: work started before the refusal" || ok
  unchanged "main job $args" "$W/in.msh"
  [ -z "$(leftovers "$W" in.msh link.msh hard.msh)" ] && ok || bad "main job $args: left $(leftovers "$W" in.msh link.msh hard.msh)"
done
# through ./ relative to the current folder, and the symlink as the input
(cd "$W" && "$H" in.msh -o ./in.msh >/dev/null 2>"$T/err"); rc=$?
[ "$rc" -eq 1 ] && grep -q '^error: -o ./in.msh is the input file in.msh' "$T/err" && ok || bad "./in.msh: exit $rc, $(cat "$T/err")"
(cd "$W" && "$H" link.msh -o in.msh >/dev/null 2>"$T/err"); rc=$?
[ "$rc" -eq 1 ] && ok || bad "input through a symlink, -o its target: exit $rc"
unchanged "./ and symlink" "$W/in.msh"
# the stage commands that write files
expect_rc 1 "convert IN IN" -- "$HEXBL" convert "$W/in.msh" "$W/link.msh"
expect_rc 1 "layer -o IN" -- "$HEXBL" layer "$W/in.msh" -o "$W/./in.msh"
expect_rc 1 "layer --inner = -o" -- "$HEXBL" layer "$W/in.msh" -o "$W/o.msh" --inner "$W/o.msh"
expect_rc 1 "valences -o IN" -- "$HEXBL" valences "$W/in.msh" -o "$W/hard.msh"
expect_rc 1 "untangle -o IN" -- "$HEXBL" untangle "$W/in.msh" -o "$W/link.msh"
unchanged "stage commands" "$W/in.msh"
[ -z "$(leftovers "$W" in.msh link.msh hard.msh)" ] && ok || bad "stage commands left $(leftovers "$W" in.msh link.msh hard.msh)"
# distinct names still work, and an output that is a symlink to another file is fine
expect_rc 0 "distinct outputs" -- "$HEXBL" "$W/in.msh" -o "$W/out.msh" --inner "$W/i.msh" --report "$W/r.json" -q
unchanged "distinct outputs" "$W/in.msh"
rm -f "$W/out.msh" "$W/i.msh" "$W/r.json"

# ---- 2. only regular files are read: a directory, a FIFO, a device: exit 2 at once
N=$T/n; mkdir "$N" "$N/dir.msh"
TO=""; command -v timeout >/dev/null 2>&1 && TO="timeout 20"
specials="$N/dir.msh /dev/zero"
if mkfifo "$N/fifo.msh" 2>/dev/null; then specials="$specials $N/fifo.msh"; else skip "mkfifo failed: no FIFO input"; fi
for f in $specials; do
  for cmd in "" info convert solve; do
    case $cmd in
      "") args="$f -o $N/out.msh --format msh" ;;
      info) args="info $f --format msh" ;;
      convert) args="convert $f $N/out.obj --format msh" ;;
      solve) args="solve $f" ;;
    esac
    # shellcheck disable=SC2086
    expect_rc 2 "input $f ($cmd)" -- $TO "$HEXBL" $args
    grep -q "^error: not-a-file: $f: not a regular file" "$T/err" && ok || bad "input $f ($cmd): message $(cat "$T/err")"
  done
  [ -z "$(leftovers "$N" dir.msh fifo.msh)" ] && ok || bad "input $f: left $(leftovers "$N" dir.msh fifo.msh)"
done
if [ -p "$N/fifo.msh" ]; then
  # a bare word (no extension) that is a FIFO: not opened (that would wait for a writer)
  (cd "$N" && $TO "$H" fifo.msh -o out.msh --format msh >/dev/null 2>"$T/err"); rc=$?
  [ "$rc" -eq 2 ] && ok || bad "FIFO input from its folder: exit $rc"
  mv "$N/fifo.msh" "$N/fifo"
  (cd "$N" && $TO "$H" fifo -o out.msh --format msh >/dev/null 2>"$T/err"); rc=$?
  [ "$rc" -eq 2 ] && grep -q 'not a regular file' "$T/err" && ok || bad "bare-word FIFO input: exit $rc $(cat "$T/err")"
  expect_rc 2 "layer --valences FIFO" -- $TO "$HEXBL" layer "$P" -o "$N/out.msh" --valences "$N/fifo"
  grep -q 'not a regular file' "$T/err" && ok || bad "layer --valences FIFO: message $(cat "$T/err")"
fi

# ---- 3. a surface that crosses itself has no inside: refused (exit 2, two faces and a
# point named), --allow-self-intersections skips the test; touching and nearly touching
# shapes are accepted
X=tests/data/selfx
for f in two_cubes poke knot; do
  expect_rc 2 "self-intersecting $f" -- "$HEXBL" "$X/$f.obj" -o "$T/x.msh" --report "$T/x.json"
  grep -q "^error: self-intersection: $X/$f.obj: faces [0-9]* and [0-9]* cross at (-*[0-9.e+-]*, -*[0-9.e+-]*, -*[0-9.e+-]*): .*--allow-self-intersections" "$T/err" && [ "$(grep -c '^error: ' "$T/err")" -eq 1 ] && ok || bad "self-intersecting $f: message $(cat "$T/err")"
  [ ! -e "$T/x.msh" ] && [ ! -e "$T/x.json" ] && ok || bad "self-intersecting $f: output written"
  expect_rc 2 "info $f" -- "$HEXBL" info "$X/$f.obj"
  grep -q '^error: self-intersection: ' "$T/err" && ok || bad "info $f: $(cat "$T/err")"
  expect_rc 2 "layer $f" -- "$HEXBL" layer "$X/$f.obj" -o "$T/x.msh"
  expect_rc 2 "valences $f" -- "$HEXBL" valences "$X/$f.obj" -o "$T/x.txt"
  expect_rc 0 "info $f --allow-self-intersections" -- "$HEXBL" info "$X/$f.obj" --allow-self-intersections
  expect_rc 0 "layer $f --allow-self-intersections" -- "$HEXBL" layer "$X/$f.obj" -o "$T/x.msh" --no-geometry --allow-self-intersections
  rm -f "$T/x.msh" "$T/x.txt"
done
# the face of two_cubes.obj that is named really is one of the first cube's and the
# other one of the second's (faces 1-6 and 7-12)
"$HEXBL" info "$X/two_cubes.obj" 2>"$T/err" >/dev/null
a=$(sed -n 's/.*faces \([0-9]*\) and \([0-9]*\) cross.*/\1/p' "$T/err"); b=$(sed -n 's/.*faces \([0-9]*\) and \([0-9]*\) cross.*/\2/p' "$T/err")
[ "${a:-0}" -ge 1 ] && [ "${a:-0}" -le 6 ] && [ "${b:-0}" -ge 7 ] && [ "${b:-0}" -le 12 ] && ok || bad "two_cubes: faces $a and $b named"
expect_rc 0 "main job two_cubes --allow-self-intersections" -- "$HEXBL" "$X/two_cubes.obj" -o "$T/x.msh" --allow-self-intersections --no-geometry -q
[ -s "$T/x.msh" ] && ok || bad "--allow-self-intersections: no layer written"
rm -f "$T/x.msh"
for f in near_cubes touch_cubes dent; do
  expect_rc 0 "not crossing: $f" -- "$HEXBL" "$X/$f.obj" -o "$T/x.msh" --no-compare -q
  [ -s "$T/x.msh" ] && ok || bad "not crossing: $f: no layer"
  rm -f "$T/x.msh"
done
# every model of the shared corpus is still accepted, but own_pinched_ridge: its lofted
# arc passes through the ridge sides (figure-eight sections for 1.76 < x < 2.7, inside out
# beyond, signed volume 0.015), so it has no inside and must be refused, at such a place
C=../shared/corpus
if [ -d "$C" ]; then
  n=0
  for f in "$C"/*.msh "$C"/*.obj "$C"/*.off "$C"/*.msh.gz; do
    [ -f "$f" ] || continue
    case $f in
      *.gz) g=$T/$(basename "$f" .gz); gzip -dc "$f" >"$g" || { bad "gzip -dc $f"; continue; } ;;
      *) g=$f ;;
    esac
    "$HEXBL" info "$g" >/dev/null 2>"$T/err"; rc=$?
    case $f in
      */own_pinched_ridge.msh)
        [ "$rc" -eq 2 ] && grep -q "^error: self-intersection: .* cross at ([12]\.[0-9]*, " "$T/err" && ok ||
          bad "corpus $f not refused as self-intersecting near 1.76 < x < 2.7: exit $rc $(head -c 300 "$T/err")" ;;
      *) [ "$rc" -eq 0 ] && n=$((n + 1)) || bad "corpus $f refused: exit $rc $(head -c 300 "$T/err")" ;;
    esac
    case $f in *.gz) rm -f "$g" ;; esac
  done
  [ "$n" -gt 0 ] && ok || bad "no corpus model read"
else
  skip "../shared/corpus not found: corpus acceptance of the self-intersection test not checked"
fi

# ---- 7. all outputs or none; short temporary names
O=$T/o; mkdir "$O"
expect_rc 2 "--report cannot be written" -- "$HEXBL" "$P" -o "$O/out.msh" --inner "$O/i.msh" --report "$O/no/such/r.json"
grep -q '^error: cannot write the report: .*no/such/r.json' "$T/err" && ok || bad "--report cannot be written: message $(cat "$T/err")"
[ -z "$(leftovers "$O")" ] && ok || bad "--report cannot be written: left $(leftovers "$O")"
expect_rc 2 "--inner cannot be written" -- "$HEXBL" "$P" -o "$O/out.msh" --inner "$O/no/such/i.msh" --report "$O/r.json"
grep -q '^error: .*no/such/i.msh' "$T/err" && ok || bad "--inner cannot be written: message $(cat "$T/err")"
[ -z "$(leftovers "$O")" ] && ok || bad "--inner cannot be written: left $(leftovers "$O")"
expect_rc 2 "layer --inner cannot be written" -- "$HEXBL" layer "$P" -o "$O/out.msh" --inner "$O/no/such/i.msh"
[ -z "$(leftovers "$O")" ] && ok || bad "layer --inner cannot be written: left $(leftovers "$O")"
# an existing output survives a failed run unchanged
printf 'old\n' >"$O/out.msh"
expect_rc 2 "failed run over an existing output" -- "$HEXBL" "$P" -o "$O/out.msh" --report "$O/no/r.json"
[ "$(cat "$O/out.msh")" = old ] && ok || bad "failed run replaced the existing output"
[ -z "$(leftovers "$O" out.msh)" ] && ok || bad "failed run over an existing output: left $(leftovers "$O" out.msh)"
rm -f "$O/out.msh"
# a legal 254-byte name (the limit is 255) for every output
long=$(printf '%0250d' 0 | tr 0 a)
expect_rc 0 "254-byte output names" -- "$HEXBL" "$P" -o "$O/$long.msh" --inner "$O/${long}i.vtk" --report "$O/${long}.jsn" -q
[ -s "$O/$long.msh" ] && [ -s "$O/${long}i.vtk" ] && [ -s "$O/$long.jsn" ] && ok || bad "254-byte output names: not all written"
[ -z "$(leftovers "$O" "$long.msh" "${long}i.vtk" "$long.jsn")" ] && ok || bad "254-byte names: left $(leftovers "$O" "$long.msh" "${long}i.vtk" "$long.jsn")"
expect_rc 0 "convert to a 254-byte name" -- "$HEXBL" convert "$P" "$O/${long}c.obj"
[ -s "$O/${long}c.obj" ] && ok || bad "convert to a 254-byte name: not written"
# valences are staged too: a 254-byte name, one "a b n" line per edge, nothing else left
rm -f "$O"/*
expect_rc 0 "valences to a 254-byte name" -- "$HEXBL" valences "$P" -o "$O/${long}.txt"
[ -z "$(leftovers "$O" "$long.txt")" ] && ok || bad "valences 254-byte name: left $(leftovers "$O" "$long.txt")"
ne=$("$HEXBL" info "$P" 2>&1 | awk '$1 == "edges" && NF == 2 {print $2; exit}')
nl=$(awk 'NF == 3 && $1 < $2 && $3 >= 1 && $3 <= 4' "$O/${long}.txt" | wc -l | tr -d ' ')
[ -n "$ne" ] && [ "$nl" = "$ne" ] && ok || bad "valences file: $nl well-formed lines for $ne edges"
expect_rc 2 "valences cannot be written" -- "$HEXBL" valences "$P" -o "$O/no/such/v.txt"
[ -z "$(leftovers "$O" "$long.txt")" ] && ok || bad "valences cannot be written: left $(leftovers "$O" "$long.txt")"
rm -f "$O"/*

# ---- 4, 8. every numeric option checked before the mesh is read (the input here does
# not exist: a read would exit 2), one error line naming option, value and range, then
# the usage hint
NX=$T/does-not-exist.msh
check_opt() { # check_opt OPTION VALUE...
  opt=$1; shift
  for v in "$@"; do
    expect_rc 1 "$opt '$v'" -- "$HEXBL" "$NX" -o "$T/u.msh" "$opt" "$v"
    n=$(grep -c '^error: ' "$T/err")
    if [ "$n" -eq 1 ] && grep -q "^error: $opt '$v': .*expected .* in [[(].*, .*[])]\$" "$T/err" &&
       grep -q '^usage: hexbl IN -o OUT' "$T/err" && [ "$(wc -l < "$T/err")" -eq 2 ]; then ok
    else bad "$opt '$v': message $(cat "$T/err")"; fi
  done
}
check_opt --dt nan inf -inf -1 0 1e300 1.5 abc ''
check_opt --time-init nan inf -inf -1 1e300 abc
check_opt --time-improve nan inf -inf -1 1e300 abc
check_opt --time-geometry nan inf -inf -1 0 1e300 abc
check_opt --thickness nan inf -inf -1 0 1e200 1e300 1e999 abc ''
check_opt --thickness-ratio nan inf -inf -1 0 1e300 abc
check_opt --proximity-fraction nan inf -inf -1 0 1e300 abc
check_opt --thickness-gradation nan inf -inf 1e300 abc
check_opt --node-bound nan inf -inf 1e300 abc
check_opt --quality-rounds nan inf -1 1001 1.5 abc ''
[ ! -e "$T/u.msh" ] && ok || bad "a bad option value left an output"
# values in range pass the check (then the missing input: exit 2)
for a in "--dt 1" "--time-init 0" "--time-geometry 1e-3" "--thickness 1e15" "--thickness-gradation -1" \
         "--thickness-gradation 0" "--node-bound 0" "--node-bound -1" "--proximity-fraction 1" "--quality-rounds 0" \
         "--quality-rounds 1000"; do
  # shellcheck disable=SC2086
  expect_rc 2 "in range: $a" -- "$HEXBL" "$NX" -o "$T/u.msh" $a
done
# a huge thickness is a layer, not an internal error
expect_rc 0 "--thickness 1e15 runs" -- "$HEXBL" "$P" -o "$T/u.msh" --thickness 1e15 --no-compare -q
rm -f "$T/u.msh"
# an option without its value
for o in -o --inner --report --thickness --dt --fix-curve --dump-subproblems; do
  expect_rc 1 "$o without a value" -- "$HEXBL" "$NX" -o "$T/u.msh" "$o"
  grep -q "^error: $o needs a value\$" "$T/err" && grep -q '^usage: ' "$T/err" && ok || bad "$o without a value: message $(cat "$T/err")"
done
# the stage commands check theirs the same way
expect_rc 1 "layer --thickness 1e200" -- "$HEXBL" layer "$NX" -o "$T/u.msh" --thickness 1e200
grep -q "^error: --thickness '1e200': out of range" "$T/err" && ok || bad "layer --thickness: $(head -n 1 "$T/err")"
expect_rc 1 "layer --fraction nan" -- "$HEXBL" layer "$NX" -o "$T/u.msh" --fraction nan
expect_rc 1 "valences --time-init nan" -- "$HEXBL" valences "$NX" -o "$T/u.txt" --time-init nan
grep -q "^error: --time-init 'nan': not finite" "$T/err" && ok || bad "valences --time-init nan: $(head -n 1 "$T/err")"
expect_rc 1 "valences --dt -1" -- "$HEXBL" valences "$NX" -o "$T/u.txt" --dt -1
expect_rc 1 "solve --time-improve inf" -- "$HEXBL" solve "$NX" --time-improve inf
expect_rc 1 "untangle --time-limit inf" -- "$HEXBL" untangle "$NX" -o "$T/u.msh" --time-limit inf
expect_rc 1 "disk --w nan" -- "$HEXBL" disk 3,3,3,3 --w nan
# the stage commands name a missing value too
for c in layer valences; do
  expect_rc 1 "$c -o without a value" -- "$HEXBL" $c "$NX" -o
  grep -q '^error: -o needs a value$' "$T/err" && ok || bad "$c -o without a value: $(head -n 1 "$T/err")"
  expect_rc 1 "$c unknown option" -- "$HEXBL" $c "$NX" -o "$T/u.x" --bogus
  grep -q "^error: unknown option or extra argument '--bogus'" "$T/err" && ok || bad "$c --bogus: $(head -n 1 "$T/err")"
done
# one --fix-curve parser for the main job and valences: the same verdicts
for a in " 1,3=2" "+1,3=2" "1, 3=2" "1,1=2" "1,3=0" "1,3=5" "1,3=2x" "1,3" "a,b=same"; do
  expect_rc 1 "main --fix-curve '$a'" -- "$HEXBL" "$NX" -o "$T/u.msh" --fix-curve "$a"
  grep -q "^error: --fix-curve '$a': expected TAG1,TAG2=N" "$T/err" && ok || bad "main --fix-curve '$a': $(head -n 1 "$T/err")"
  expect_rc 1 "valences --fix-curve '$a'" -- "$HEXBL" valences "$NX" -o "$T/u.txt" --fix-curve "$a"
  grep -q "^error: --fix-curve '$a': expected TAG1,TAG2=N" "$T/err" && ok || bad "valences --fix-curve '$a': $(head -n 1 "$T/err")"
done
for a in "1,3=2" "-1,3=4" "1,3=same"; do
  expect_rc 2 "main --fix-curve '$a' parses" -- "$HEXBL" "$NX" -o "$T/u.msh" --fix-curve "$a"
  expect_rc 2 "valences --fix-curve '$a' parses" -- "$HEXBL" valences "$NX" -o "$T/u.txt" --fix-curve "$a"
done
# --dump-subproblems naming an existing regular file: refused, the file untouched
cp "$P" "$T/dumpfile"
expect_rc 1 "--dump-subproblems FILE" -- "$HEXBL" "$P" -o "$T/u.msh" --dump-subproblems "$T/dumpfile"
grep -q "^error: --dump-subproblems '$T/dumpfile': exists and is not a directory" "$T/err" && ok || bad "--dump-subproblems FILE: $(cat "$T/err")"
expect_rc 1 "valences --dump-subproblems FILE" -- "$HEXBL" valences "$P" -o "$T/u.txt" --dump-subproblems "$T/dumpfile"
cmp -s "$P" "$T/dumpfile" && [ ! -e "$T/u.msh" ] && [ ! -e "$T/u.txt" ] && ok || bad "--dump-subproblems FILE: file changed or output left"
rm -f "$T/dumpfile"

# ---- 9. inputs without faces (these are in tests/data/bad, which t_main.sh also runs:
# under SANITIZE=1 they used to abort on a memcpy from NULL)
for f in tests/data/bad/empty.obj tests/data/bad/garbage.obj tests/data/bad/nodes_only.msh tests/data/bad/lines_only.msh; do
  for cmd in info layer valences; do
    case $cmd in
      info) expect_rc 2 "$cmd $f" -- "$HEXBL" info "$f" ;;
      layer) expect_rc 2 "$cmd $f" -- "$HEXBL" layer "$f" -o "$T/u.msh" ;;
      valences) expect_rc 2 "$cmd $f" -- "$HEXBL" valences "$f" -o "$T/u.txt" ;;
    esac
    [ "$(grep -c '^error: ' "$T/err")" -eq 1 ] && ok || bad "$cmd $f: $(cat "$T/err")"
  done
  expect_rc 2 "main job $f" -- "$HEXBL" "$f" -o "$T/u.msh" --report "$T/u.json"
  [ ! -e "$T/u.msh" ] && [ ! -e "$T/u.json" ] && [ ! -e "$T/u.txt" ] && ok || bad "$f: output written"
done

done_tests
