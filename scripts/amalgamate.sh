#!/bin/sh
# amalgamate.sh -- write the single-file library: OUTDIR/hexbl.c (every library source in
# one translation unit, only the public hbl_* API external) and OUTDIR/hexbl.h (the public
# header, verbatim). `make amalgamation` runs it into dist/ and then checks the result
# (scripts/amalgamate_check.sh); tests/t_amalgamation.sh runs it into a temporary folder.
#
# Usage: sh scripts/amalgamate.sh [OUTDIR]        (default: dist)
#
# The sources are taken as the Makefile takes them (src/*.c minus src/cli*.c, then
# tables/*.c, sorted), so a new file is picked up without editing this script. Nothing in
# src/ is edited: what makes plain concatenation fail is undone in the copy:
#  - feature-test macros (#define _..._SOURCE) are hoisted above everything, once each
#    (the largest value when files disagree), and so are the system #includes: a
#    feature macro must precede the first system header of the translation unit;
#  - the internal headers (src/*.h except hexbl.h and cli*.h, tables/*.h) come once, in
#    include order, with their cross-file declarations made static: `extern` becomes
#    `static`, a column-0 hbli_ function declaration gets `static` (C11 6.2.2p5: the
#    later definition without a storage class keeps internal linkage). They are marked
#    unused (GCC/Clang attribute): some exist for the tests only;
#  - in the .c files a column-0 hbli_ definition gets `static` too (an object defined
#    without `static` after a static declaration would be an error);
#  - every file-scope name a .c file defines (static functions and objects, typedef,
#    struct/union/enum tags, enum constants; our style puts them at column 0) is renamed
#    for that file's chunk by `#define name name__<file>` ... `#undef name`. Renaming
#    all of them, not only the ones two files define, also keeps a later file's local
#    variables from shadowing an earlier file's statics (-Wshadow) and keeps the statics
#    clear of what the hoisted system headers declare (unistd.h for every file now);
#    a name that also appears in one of our headers (a struct member, say) cannot be
#    renamed by a macro: if two files define it the script fails and names it;
#  - the macros a .c file defines are #undef'd after its chunk (not a fallback
#    definition under `#ifndef NAME`), so they do not leak into the next files;
#  - `#line` directives keep compiler messages pointing at src/<file>.c:<line> (removed
#    lines become empty lines, so the numbering holds); the generated lines between two
#    files are reported as hexbl.c:<line>.
# The output depends on the sources only (C locale, sorted lists, no dates): two runs give
# byte-identical files.
set -eu
LC_ALL=C
export LC_ALL

root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-dist}
mkdir -p "$out"
out=$(cd "$out" && pwd)
cd "$root"

die() { echo "amalgamate.sh: $*" >&2; exit 1; }

srcs=$(ls src/*.c tables/*.c 2>/dev/null | grep -v '^src/cli' | sort)
hdrs=$(ls src/*.h tables/*.h 2>/dev/null | grep -v '^src/hexbl\.h$' | grep -v '^src/cli' | sort)
[ -n "$srcs" ] || die "no sources under src/"
[ -f src/hexbl.h ] || die "src/hexbl.h missing"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-amalg-XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# ---- strip comments, string and character literals (keeps the line structure) --------
STRIP='
{
    line = $0; res = ""; i = 1; n = length(line)
    while (i <= n) {
        c = substr(line, i, 1)
        if (incomment) {
            if (c == "*" && substr(line, i + 1, 1) == "/") { incomment = 0; i += 2; res = res " " }
            else i++
            continue
        }
        if (c == "/" && substr(line, i + 1, 1) == "*") { incomment = 1; i += 2; continue }
        if (c == "/" && substr(line, i + 1, 1) == "/") break
        if (c == "\"" || c == "'\''") {
            q = c; i++
            while (i <= n) {
                d = substr(line, i, 1)
                if (d == "\\") { i += 2; continue }
                i++
                if (d == q) break
            }
            res = res q q
            continue
        }
        res = res c; i++
    }
    print res
}'

# ---- identifiers of our headers (names a macro must not rename) -----------------------
for h in src/hexbl.h $hdrs; do awk "$STRIP" "$h"; done |
    tr -c 'A-Za-z0-9_' '\n' | grep '^[A-Za-z_]' | sort -u >"$tmp/header_ids"

# ---- per .c file: file-scope names (D) and macros to #undef after the chunk (M) -------
SCAN='
function id_before(s,   a, n) {      # last identifier of s
    n = split(s, a, /[^A-Za-z0-9_]+/)
    while (n > 0 && a[n] == "") n--
    return n > 0 ? a[n] : ""
}
function enum_items(body,   items, n, k, t) {
    n = split(body, items, ",")
    for (k = 1; k <= n; k++) {
        t = items[k]; sub(/^[ \t]+/, "", t)
        if (match(t, /^[A-Za-z_][A-Za-z0-9_]*/)) print "D", substr(t, 1, RLENGTH)
    }
}
inenum {
    t = $0
    if (index(t, "}")) { sub(/}.*/, "", t); enum_items(ebody " " t); inenum = 0
        s = $0; sub(/^[^}]*}[ \t]*/, "", s); if (match(s, /^[A-Za-z_][A-Za-z0-9_]*/)) print "D", substr(s, 1, RLENGTH)
    } else ebody = ebody " " t
    next
}
/^[ \t]*#[ \t]*define[ \t]+[A-Za-z_]/ {
    s = $0; sub(/^[ \t]*#[ \t]*define[ \t]+/, "", s); match(s, /^[A-Za-z_][A-Za-z0-9_]*/)
    print "M", substr(s, 1, RLENGTH); next
}
/^[ \t]*#[ \t]*if(ndef[ \t]+|[ \t]+!defined)/ {
    s = $0; sub(/^[ \t]*#[ \t]*if(ndef[ \t]+|[ \t]+!defined[ \t]*\(?[ \t]*)/, "", s)
    match(s, /^[A-Za-z_][A-Za-z0-9_]*/); print "G", substr(s, 1, RLENGTH); next
}
/^(typedef[ \t]+)?(enum|struct|union)[ \t]+[A-Za-z_][A-Za-z0-9_]*/ {
    s = $0; sub(/^(typedef[ \t]+)?(enum|struct|union)[ \t]+/, "", s)
    match(s, /^[A-Za-z_][A-Za-z0-9_]*/); print "D", substr(s, 1, RLENGTH)
}
/^(typedef[ \t]+)?enum[ \t]*([A-Za-z_][A-Za-z0-9_]*)?[ \t]*\{/ {
    t = $0; sub(/^[^{]*\{/, "", t)
    if (index(t, "}")) { s = t; sub(/}.*/, "", t); enum_items(t)
        sub(/^[^}]*}[ \t]*/, "", s); if (match(s, /^[A-Za-z_][A-Za-z0-9_]*/)) print "D", substr(s, 1, RLENGTH)
    } else { inenum = 1; ebody = t }
    next
}
/^\}[ \t]*[A-Za-z_][A-Za-z0-9_]*[ \t]*;/ {
    s = $0; sub(/^\}[ \t]*/, "", s); match(s, /^[A-Za-z_][A-Za-z0-9_]*/); print "D", substr(s, 1, RLENGTH); next
}
/^typedef[ \t]/ && /;[ \t]*$/ {
    s = $0; sub(/;[ \t]*$/, "", s)
    if (match(s, /\([ \t]*\*[ \t]*[A-Za-z_][A-Za-z0-9_]*/)) { t = substr(s, RSTART, RLENGTH); print "D", id_before(t) }
    else { sub(/\[.*$/, "", s); print "D", id_before(s) }
    next
}
/^static[ \t]/ {
    s = $0
    if (match(s, /^static[^(=]*\([ \t]*\*[ \t]*[A-Za-z_][A-Za-z0-9_]*/)) t = id_before(substr(s, 1, RLENGTH))
    else { sub(/[(\[=;,].*$/, "", s); t = id_before(s) }
    if (t != "" && !(t in kw)) print "D", t
}
BEGIN {
    split("auto break case char const continue default do double else enum extern float for goto if inline int long register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while _Bool _Complex _Noreturn _Static_assert _Thread_local _Alignas _Alignof _Atomic _Generic", w, " ")
    for (i in w) kw[w[i]] = 1
}'

: >"$tmp/defs"
for f in $srcs; do
    awk "$STRIP" "$f" | awk "$SCAN" | sort -u | awk -v f="$f" '{ print $1, $2, f }' >>"$tmp/defs"
done

# Names defined by two files that a macro cannot rename: stop here, naming them.
awk '$1 == "D" { print $2, $3 }' "$tmp/defs" | sort -u >"$tmp/d_pairs"
awk '{ n[$1]++; f[$1] = f[$1] " " $2 } END { for (k in n) if (n[k] > 1) print k, f[k] }' \
    "$tmp/d_pairs" | sort >"$tmp/multi"
awk 'NR == FNR { h[$1] = 1; next } ($1 in h)' "$tmp/header_ids" "$tmp/multi" >"$tmp/blocked"
if [ -s "$tmp/blocked" ]; then
    echo "amalgamate.sh: these file-scope names are defined in more than one file and also" >&2
    echo "appear in a header, so a #define cannot rename them per file (rename one of them):" >&2
    cat "$tmp/blocked" >&2
    exit 1
fi

# ---- feature-test macros and system includes, hoisted --------------------------------
HOIST='
/^[ \t]*#[ \t]*if/ { depth++ }
/^[ \t]*#[ \t]*endif/ { depth-- }
/^[ \t]*#[ \t]*define[ \t]+_[A-Z0-9_]*_SOURCE([ \t]|$)/ {
    s = $0; sub(/^[ \t]*#[ \t]*define[ \t]+/, "", s); n = split(s, a, /[ \t]+/)
    print "F", a[1], (n > 1 ? a[2] : "")
}
/^[ \t]*#[ \t]*include[ \t]*</ && depth <= base {
    s = $0; sub(/^[ \t]*#[ \t]*include[ \t]*</, "", s); sub(/>.*/, "", s); print "I", s
}'
{
    for f in $srcs; do awk -v base=0 "$HOIST" "$f"; done
    for h in $hdrs; do awk -v base=1 "$HOIST" "$h"; done
} | sort -u >"$tmp/hoist"

# ---- internal headers in include order (each after the local headers it includes) -----
header_order() {
    for h in $hdrs; do visit "$h"; done
}
visit() {
    case " $visited " in *" $1 "*) return 0 ;; esac
    visited="$visited $1"
    for inc in $(sed -n 's/^[ \t]*#[ \t]*include[ \t]*"\([^"]*\)".*/\1/p' "$1"); do
        dep=$(resolve "$inc") || die "$1: #include \"$inc\" is not one of src/*.h, tables/*.h"
        [ "$dep" = src/hexbl.h ] || visit "$dep"
    done
    echo "$1"
}
resolve() {
    for d in src tables; do
        if [ -f "$d/$1" ]; then echo "$d/$1"; return 0; fi
    done
    return 1
}
visited=""
ordered=$(header_order)

# ---- emit one file (mode h: internal header, mode c: library source) ------------------
EMIT='
function colzero_hbli_decl(s) {
    return s ~ /^[A-Za-z_]/ && s !~ /^(static|typedef|extern|struct|union|enum|return|if|else|for|while|do|switch|case|default|goto)[^A-Za-z0-9_]/ &&
           s ~ /^[^(]*hbli_[A-Za-z0-9_]*[ \t]*[(\[=;]/
}
/^[ \t]*#[ \t]*if/ { depth++ }
/^[ \t]*#[ \t]*endif/ { depth-- }
/^[ \t]*#[ \t]*define[ \t]+_[A-Z0-9_]*_SOURCE([ \t]|$)/ { print ""; next }
/^[ \t]*#[ \t]*include[ \t]*</ && depth <= base { print ""; next }
/^[ \t]*#[ \t]*include[ \t]*"/ { print ""; next }
{ line = $0 }
mode == "h" && line ~ /^extern[ \t]/ { sub(/^extern[ \t]+/, "static HBLI_AMALG_UNUSED ", line) }
mode == "h" && colzero_hbli_decl(line) { line = "static HBLI_AMALG_UNUSED " line }
mode == "c" && line ~ /^extern[ \t]/ { sub(/^extern[ \t]+/, "static ", line) }
mode == "c" && colzero_hbli_decl(line) { line = "static " line }
{ print line }'

{
    echo "/*"
    echo " * hexbl.c -- hexbl $(sed -n 's/^#define HBL_VERSION_STRING "\(.*\)"/\1/p' src/hexbl.h) as one C11 source file. GENERATED by scripts/amalgamate.sh"
    echo " * (\`make amalgamation\`); do not edit. Compile it next to hexbl.h:"
    echo " *     cc -std=c11 -O2 -c hexbl.c        (link with -lm)"
    echo " * Only the hbl_* functions of hexbl.h are external; everything else is static."
    echo " * MIT licence, see LICENSE. Made from:"
    for f in $ordered $srcs; do echo " *   $f"; done
    echo " */"
    awk '$1 == "F" { v[$2] = $3 } END { for (k in v) print "#define " k (v[k] == "" ? "" : " " v[k]) }' \
        "$tmp/hoist" | sort
    echo ""
    awk '$1 == "I" { print "#include <" $2 ">" }' "$tmp/hoist"
    echo ""
    echo "#include \"hexbl.h\""
    echo ""
    echo "#if defined(__GNUC__) || defined(__clang__)"
    echo "#define HBLI_AMALG_UNUSED __attribute__((unused))"
    echo "#else"
    echo "#define HBLI_AMALG_UNUSED"
    echo "#endif"
    for h in $ordered; do
        echo ""
        echo "#line 1 \"$h\""
        awk -v mode=h -v base=1 "$EMIT" "$h"
    done
    for f in $srcs; do
        tag=$(basename "$f" .c | tr -c 'A-Za-z0-9_\n' '_')
        awk -v f="$f" '$1 == "D" && $3 == f { print $2 }' "$tmp/defs" |
            awk 'NR == FNR { h[$1] = 1; next } !($1 in h)' "$tmp/header_ids" - >"$tmp/ren"
        awk -v f="$f" '$3 == f && $1 == "G" { g[$2] = 1 } $3 == f && $1 == "M" { m[$2] = 1 }
            END { for (k in m) if (!(k in g) && k !~ /^_[A-Z0-9_]*_SOURCE$/) print k }' \
            "$tmp/defs" | sort >"$tmp/mac"
        echo ""
        echo "#line @HERE@"
        echo "/* ==== $f ==== */"
        awk -v t="$tag" '{ print "#define " $1 " " $1 "__" t }' "$tmp/ren"
        echo "#line 1 \"$f\""
        awk -v mode=c -v base=0 "$EMIT" "$f"
        awk '{ print "#undef " $1 }' "$tmp/ren" "$tmp/mac"
    done
} | awk '/^#line @HERE@$/ { print "#line " (NR + 1) " \"hexbl.c\""; next } { print }' >"$tmp/hexbl.c"

cp src/hexbl.h "$tmp/hexbl.h"
mv "$tmp/hexbl.c" "$out/hexbl.c"
mv "$tmp/hexbl.h" "$out/hexbl.h"
