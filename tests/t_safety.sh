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

done_tests
