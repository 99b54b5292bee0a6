#!/bin/sh
# make fuzz: build one libFuzzer target per reader with clang
# (-fsanitize=fuzzer,address,undefined) into build/fuzz/ and run each for $1 seconds
# (default 60) on a seed corpus made from tests/data. Not part of make check.
# Crash inputs are left in build/fuzz/ as crash-*; exit status 1 if any target failed.
SECONDS_EACH=${1:-60}
CLANG=${CLANG:-clang}
OUT=build/fuzz
mkdir -p "$OUT" || exit 1
if ! command -v "$CLANG" >/dev/null 2>&1; then
  echo "make fuzz: $CLANG not found (install clang)"; exit 1
fi
# Is the libFuzzer runtime there? (Debian: libclang-rt-14-dev)
printf 'int LLVMFuzzerTestOneInput(const char *d, unsigned long n){(void)d;(void)n;return 0;}\n' \
  > "$OUT/probe.c"
if ! "$CLANG" -fsanitize=fuzzer -o "$OUT/probe" "$OUT/probe.c" >/dev/null 2>&1; then
  echo "make fuzz: the libFuzzer runtime is missing (Debian: apt-get install libclang-rt-14-dev)"
  exit 1
fi
# The readers need only core.c and the io files: compile those once, instrumented
# (fuzzer-no-link), and link each target against them.
FLAGS="-std=c11 -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -Isrc -Itables"
OBJS=""
for src in src/core.c src/io.c src/io_*.c; do
  obj="$OUT/$(basename "$src" .c).o"
  # shellcheck disable=SC2086
  if ! "$CLANG" $FLAGS -fsanitize=fuzzer-no-link -c "$src" -o "$obj"; then
    echo "make fuzz: cannot compile $src"; exit 1
  fi
  OBJS="$OBJS $obj"
done
status=0
for fmt in msh obj off medit vtk; do
  case $fmt in
    msh) F=HBL_FMT_MSH41; EXT="msh" ;;
    obj) F=HBL_FMT_OBJ; EXT="obj" ;;
    off) F=HBL_FMT_OFF; EXT="off" ;;
    medit) F=HBL_FMT_MEDIT; EXT="mesh" ;;
    vtk) F=HBL_FMT_VTK; EXT="vtk" ;;
  esac
  bin="$OUT/fuzz_$fmt"
  echo "== $bin"
  # shellcheck disable=SC2086
  if ! "$CLANG" $FLAGS -fsanitize=fuzzer -DFUZZ_FORMAT=$F -o "$bin" tests/fuzz/fuzz_read.c $OBJS -lm; then
    echo "make fuzz: cannot build $bin"; status=1; continue
  fi
  corpus="$OUT/corpus_$fmt"
  mkdir -p "$corpus"
  for f in tests/data/*."$EXT" tests/data/bad/*."$EXT"; do
    [ -f "$f" ] && cp "$f" "$corpus/"
  done
  if ! (cd "$OUT" && "./fuzz_$fmt" -max_total_time="$SECONDS_EACH" -max_len=8192 \
          -rss_limit_mb=2048 -print_final_stats=1 "corpus_$fmt" 2>"fuzz_$fmt.log"); then
    echo "FAIL fuzz_$fmt: see $OUT/fuzz_$fmt.log and $OUT/crash-*"; status=1
  fi
  grep -E '^(stat::number_of_executed_units|stat::peak_rss_mb)|^#[0-9]+.*DONE' "$OUT/fuzz_$fmt.log" | tail -3
done
exit $status
