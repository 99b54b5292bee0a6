#!/bin/sh
# Reader speed and memory on a generated 1M-quad MSH 4.1 ASCII file (bench/io_read.c).
# $1: the optimised build folder (build/bench).
B=${1:-build/bench}
if [ ! -x "$B/io_read" ]; then echo "bench_io: $B/io_read not built"; exit 1; fi
"$B/io_read" 1000
