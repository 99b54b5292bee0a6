#!/bin/sh
# Disk-triangulation queries (bench_disk) and the table generator's run time and output
# size, the generator writing into a temporary folder (tables/ is left alone).
B=${1:-build/bench}
"$B/bench_disk" || echo "bench_disk failed"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-bench-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
${CC:-cc} -std=c11 -O2 -o "$tmp/gen" scripts/gen_disk_tables.c -lm || { echo "generator build failed"; exit 1; }
"$tmp/gen" "$tmp" | grep -E "^tables:|^generation time|^checksum"
if cmp -s "$tmp/disk_tables.c" tables/disk_tables.c && cmp -s "$tmp/disk_tables.h" tables/disk_tables.h; then
  echo "regenerated tables identical to the checked-in ones"
else
  echo "regenerated tables DIFFER from the checked-in ones"
fi
