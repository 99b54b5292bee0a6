#!/bin/sh
# t_amalgamation.sh -- the single-file library (scripts/amalgamate.sh, `make amalgamation`):
# generated into a temporary folder, reproducible, compiles alone without a warning, only
# the hbl_* API external, every library source in it; tests/embed_cube.c (a program that
# meshes a cube from arrays and checks the layer) built against it and against the
# library archive, both passing and giving the same layer bits; the command built on it
# writes the same layer files as build/hexbl.
. tests/sh_harness.sh
CC=${CC:-cc}
B=$(dirname "$HEXBL")
WARN="-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror"
SAN=""
# the embedding programs link against $B's library: built with the same sanitizer as it
case "$B" in
  *sanitize*) SAN="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all" ;;
  *tsan*) SAN="-fsanitize=thread -fno-omit-frame-pointer" ;;
esac
A="$T_TMP/a"

# -- generation, reproducible byte for byte, header verbatim
expect_rc 0 "generate" -- sh scripts/amalgamate.sh "$A"
if [ -f "$A/hexbl.c" ] && [ -f "$A/hexbl.h" ]; then ok; else bad "generate: hexbl.c / hexbl.h missing"; fi
expect_rc 0 "generate again" -- sh scripts/amalgamate.sh "$T_TMP/b"
cmp -s "$A/hexbl.c" "$T_TMP/b/hexbl.c" && ok || bad "two runs give different hexbl.c"
cmp -s "$A/hexbl.h" src/hexbl.h && ok || bad "dist hexbl.h differs from src/hexbl.h"

# -- every library source is in it, no CLI source
missing=""
for f in $(ls src/*.c tables/*.c | grep -v '^src/cli'); do
  grep -qx "#line 1 \"$f\"" "$A/hexbl.c" || missing="$missing $f"
done
[ -z "$missing" ] && ok || bad "sources missing from hexbl.c:$missing"
grep -q '^#line 1 "src/cli' "$A/hexbl.c" && bad "a CLI source is in hexbl.c" || ok

# -- compiles alone (from its own folder, nothing of the repo on the include path)
mkdir -p "$T_TMP/alone" && cp "$A/hexbl.c" "$A/hexbl.h" "$T_TMP/alone/"
compile_quiet() { # NAME CC FLAGS...: compile hexbl.c in the lone folder, no output allowed
  name=$1; c=$2; shift 2
  (cd "$T_TMP/alone" && "$c" "$@" -c hexbl.c -o hexbl.o) >"$T_TMP/cc.log" 2>&1; rc=$?
  if [ "$rc" -eq 0 ] && [ ! -s "$T_TMP/cc.log" ]; then ok
  else bad "$name: exit $rc, output: $(head -c 600 "$T_TMP/cc.log")"; fi
}
compile_quiet "$CC -std=c11" "$CC" -std=c11
compile_quiet "$CC -std=c11 -Wall -Wextra" "$CC" -std=c11 -Wall -Wextra
for c in gcc clang; do
  if command -v "$c" >/dev/null 2>&1; then
    compile_quiet "$c -std=c11 $WARN" "$c" -std=c11 $WARN
  else
    skip "$c not installed"
  fi
done

# -- only the API is external (object of the last compile)
O="$T_TMP/alone/hexbl.o"
if ! command -v nm >/dev/null 2>&1; then
  skip "nm not installed: symbol checks"
elif [ -f "$O" ]; then
  nm -g --defined-only "$O" | awk '{ print $NF }' | LC_ALL=C sort -u >"$T_TMP/ext"
  tr -c 'A-Za-z0-9_' '\n' <src/hexbl.h | grep '^hbl_' | LC_ALL=C sort -u >"$T_TMP/api"
  stray=$(grep -v '^hbl_' "$T_TMP/ext" | head -n 20 | tr '\n' ' ')
  [ -z "$stray" ] && ok || bad "non-API external symbols: $stray"
  undeclared=$(LC_ALL=C comm -23 "$T_TMP/ext" "$T_TMP/api" | tr '\n' ' ')
  [ -z "$undeclared" ] && ok || bad "external symbols hexbl.h does not declare: $undeclared"
  grep -qx hbl_surface_build "$T_TMP/ext" && grep -qx hbl_layer_geometry "$T_TMP/ext" && ok ||
    bad "API functions missing from the object"
  # nothing of ours left for the linker to find elsewhere
  unresolved=$(nm -u "$O" | awk '{ print $NF }' | grep '^hbl' | tr '\n' ' ')
  [ -z "$unresolved" ] && ok || bad "undefined hbl symbols in hexbl.o: $unresolved"
else
  bad "no object to inspect"
fi

# -- the embedding program against the amalgamation and against the library archive
run_embed() { # NAME EXE: exit 0, all checks passed; its summary line into $T_TMP/NAME.line
  "$2" >"$T_TMP/$1.out" 2>&1; rc=$?
  line=$(grep '^embed_cube:' "$T_TMP/$1.out")
  case "$rc:$line" in
    "0:embed_cube: "*" hexes, layer hash "*", "*" passed, 0 failed") ok ;;
    *) bad "$1: exit $rc: $(head -c 800 "$T_TMP/$1.out")" ;;
  esac
  echo "$line" >"$T_TMP/$1.line"
}
# shellcheck disable=SC2086
if "$CC" -std=c11 $WARN $SAN -I"$T_TMP/alone" -o "$T_TMP/embed_amalg" tests/embed_cube.c \
    "$T_TMP/alone/hexbl.c" -lm >"$T_TMP/cc.log" 2>&1; then
  ok; run_embed amalg "$T_TMP/embed_amalg"
else
  bad "embed_cube + hexbl.c: $(head -c 600 "$T_TMP/cc.log")"
fi
if [ -f "$B/libhexbl.a" ]; then
  # shellcheck disable=SC2086
  if "$CC" -std=c11 $WARN $SAN -Isrc -o "$T_TMP/embed_lib" tests/embed_cube.c "$B/libhexbl.a" \
      -lm >"$T_TMP/cc.log" 2>&1; then
    ok; run_embed lib "$T_TMP/embed_lib"
  else
    bad "embed_cube + libhexbl.a: $(head -c 600 "$T_TMP/cc.log")"
  fi
  if [ -s "$T_TMP/amalg.line" ] && [ -s "$T_TMP/lib.line" ]; then
    cmp -s "$T_TMP/amalg.line" "$T_TMP/lib.line" && ok ||
      bad "amalgamation and library differ: '$(cat "$T_TMP/amalg.line")' vs '$(cat "$T_TMP/lib.line")'"
  fi
else
  bad "$B/libhexbl.a not built"
fi

# -- the command built on the amalgamation (it uses hexbl.h only) writes the same files
if [ -f "$O" ] && "$CC" -std=c11 -I"$T_TMP/alone" -o "$T_TMP/hexbl_amalg" src/cli*.c "$O" -lm \
    >"$T_TMP/cc.log" 2>&1; then
  ok
  for m in tiny_schneiders_pyramid_64q structured_cube_864q; do
    expect_rc 0 "layer $m (amalgamation)" -- "$T_TMP/hexbl_amalg" layer "tests/data/$m.msh" \
      -o "$T_TMP/$m.amalg.msh" --valences solve
    expect_rc 0 "layer $m (library)" -- "$HEXBL" layer "tests/data/$m.msh" \
      -o "$T_TMP/$m.lib.msh" --valences solve
    cmp -s "$T_TMP/$m.amalg.msh" "$T_TMP/$m.lib.msh" && ok ||
      bad "layer $m: the amalgamation's command writes a different file"
  done
else
  bad "CLI on the amalgamation: $(head -c 600 "$T_TMP/cc.log")"
fi
done_tests
