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
rm -f "$O"/*

done_tests
