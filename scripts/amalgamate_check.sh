#!/bin/sh
# amalgamate_check.sh -- verify an amalgamation written by scripts/amalgamate.sh:
#  - DIR/hexbl.c compiles alone with the project's warnings as errors (-std=c11 -Wall
#    -Wextra -Wpedantic -Wshadow -Wconversion -Werror), at -O0, -O2 and -O3, with every
#    compiler given (default: gcc and clang, those installed; at least one must be);
#  - the object defines no external symbol but the hbl_* functions of hexbl.h (no hbli_*,
#    no file-scope name left external).
# Usage: sh scripts/amalgamate_check.sh DIR [CC...]. Exit 1 with the reason otherwise.
set -u
LC_ALL=C
export LC_ALL
dir=${1:?usage: amalgamate_check.sh DIR [CC...]}
shift
[ $# -gt 0 ] || set -- gcc clang
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-amalg-check-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
WARN="-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror"
fail=0
ran=0
for cc in "$@"; do
    command -v "$cc" >/dev/null 2>&1 || { echo "amalgamate_check: $cc not installed, skipped"; continue; }
    for opt in -O0 -O2 -O3; do
        # shellcheck disable=SC2086
        if ! "$cc" -std=c11 $opt $WARN -c "$dir/hexbl.c" -o "$tmp/hexbl.o" >"$tmp/log" 2>&1 ||
            [ -s "$tmp/log" ]; then
            echo "amalgamate_check: $cc -std=c11 $opt $WARN -c hexbl.c failed:"
            head -n 40 "$tmp/log"
            fail=1
            continue
        fi
        ran=$((ran + 1))
    done
    [ -f "$tmp/hexbl.o" ] || continue
    nm -g --defined-only "$tmp/hexbl.o" | awk '{ print $NF }' | sort -u >"$tmp/ext"
    tr -c 'A-Za-z0-9_' '\n' <"$dir/hexbl.h" | grep '^hbl_' | sort -u >"$tmp/api"
    if grep -v '^hbl_' "$tmp/ext" >"$tmp/stray"; then
        echo "amalgamate_check: $cc: external symbols outside the API (should be static):"
        cat "$tmp/stray"
        fail=1
    fi
    if comm -23 "$tmp/ext" "$tmp/api" | grep . >"$tmp/undeclared"; then
        echo "amalgamate_check: $cc: external hbl_ symbols that hexbl.h does not declare:"
        cat "$tmp/undeclared"
        fail=1
    fi
    [ -s "$tmp/ext" ] || { echo "amalgamate_check: $cc: no external symbol at all"; fail=1; }
    rm -f "$tmp/hexbl.o"
done
[ "$ran" -gt 0 ] || { echo "amalgamate_check: no compiler ran"; exit 1; }
[ "$fail" -eq 0 ] && echo "amalgamate_check: $dir/hexbl.c OK ($ran compiles, $(wc -l <"$tmp/ext") external hbl_ symbols)"
exit "$fail"
