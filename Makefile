# hexbl -- all-hexahedral boundary layers.  C11, libc (with its POSIX threads) and libm only.
#
# Targets
#   all       build/libhexbl.a and build/hexbl (default)
#   check     build, then run every test (tests/t_*.c programs and tests/t_*.sh scripts)
#   check-long  check plus the long cases (HBL_LONG=1: 10k-hex untangling grids)
#   demo      run build/hexbl on a mesh shipped in tests/data and show what it did
#   bench     build -O3 -DNDEBUG and run the benchmarks of bench/ (reports, not tests)
#   bench-corpus  the paper's 5.1 experiment: hexbl and hexbl --extrude on every mesh of
#             DIR (default ../shared/corpus), a table row per mesh and the summary;
#             ARGS=... passes options to both runs
#   tables    regenerate tables/ with the generator in scripts/ (the build never does)
#   amalgamation  dist/hexbl.c + dist/hexbl.h: the library as one C11 file (only hbl_*
#             external), checked with gcc and clang (warnings as errors) and nm
#   fuzz      libFuzzer targets per reader (clang), 60 s each on tests/data seeds
#   install   PREFIX=/usr/local: binary, static library, hexbl.h, pkg-config file
#   clean     remove build/
#
# Variables
#   CC=gcc|clang   compiler (both must build with the warnings below as errors)
#   SANITIZE=1     -fsanitize=address,undefined (objects go to build/sanitize/)
#   TSAN=1         -fsanitize=thread (build/tsan/): the threads of hbl_parallel
#   STATIC=1       link build/hexbl fully statically
#   PREFIX, DESTDIR  for install
#   FUZZ_SECONDS   seconds per fuzz target (default 60)

CC       ?= cc
PREFIX   ?= /usr/local
WARN     := -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Werror
OPT      ?= -O3 -g
CFLAGS   ?=
ALLCFLAGS = -std=c11 $(OPT) $(WARN) -ffp-contract=off -Isrc -Itables $(CFLAGS)
LDLIBS   := -lm -pthread

ifeq ($(SANITIZE),1)
  B := build/sanitize
  ALLCFLAGS += -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
  LDFLAGS   += -fsanitize=address,undefined
else ifeq ($(TSAN),1)
  B := build/tsan
  ALLCFLAGS += -fsanitize=thread -fno-omit-frame-pointer
  LDFLAGS   += -fsanitize=thread
else
  B := build
endif
ifeq ($(STATIC),1)
  LDFLAGS += -static
endif

LIB_SRC  := $(sort $(filter-out src/cli%.c,$(wildcard src/*.c)) $(wildcard tables/*.c))
CLI_SRC  := $(sort $(wildcard src/cli*.c))
TEST_SRC := $(sort $(wildcard tests/t_*.c))
BENCH_SRC:= $(sort $(wildcard bench/*.c))

LIB_OBJ  := $(patsubst %.c,$(B)/obj/%.o,$(LIB_SRC))
CLI_OBJ  := $(patsubst %.c,$(B)/obj/%.o,$(CLI_SRC))
TEST_BIN := $(patsubst tests/%.c,$(B)/tests/%,$(TEST_SRC))
BENCH_BIN:= $(patsubst bench/%.c,build/bench/%,$(BENCH_SRC))

LIB := $(B)/libhexbl.a
BIN := $(B)/hexbl

.PHONY: all check check-long demo bench bench-corpus tables amalgamation fuzz install clean
all: $(LIB) $(BIN)

$(B)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(ALLCFLAGS) -MMD -MP -c $< -o $@

$(LIB): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	ar rcs $@ $^

$(BIN): $(CLI_OBJ) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $(CLI_OBJ) $(LIB) $(LDLIBS)

$(B)/tests/%: tests/%.c tests/test.h $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(ALLCFLAGS) -D_POSIX_C_SOURCE=200809L -Itests -MMD -MP $(LDFLAGS) -o $@ $< $(LIB) $(LDLIBS)

check: all $(TEST_BIN)
	@sh tests/run.sh $(B)

# check plus the longer cases (the 10k-hex untangling grids of ../shared/untangle).
check-long: all $(TEST_BIN)
	@HBL_LONG=1 sh tests/run.sh $(B)

demo: all
	@sh tests/demo.sh $(B)

# Benchmarks always use an optimised, assertion-free build of their own.
build/bench/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) -std=c11 -O3 -DNDEBUG $(WARN) -ffp-contract=off -Isrc -Itables $(CFLAGS) -MMD -MP -c $< -o $@

BENCH_LIB_OBJ := $(patsubst %.c,build/bench/obj/%.o,$(LIB_SRC))
BENCH_CLI_OBJ := $(patsubst %.c,build/bench/obj/%.o,$(CLI_SRC))
build/bench/libhexbl.a: $(BENCH_LIB_OBJ)
	rm -f $@
	ar rcs $@ $^
build/bench/hexbl: $(BENCH_CLI_OBJ) build/bench/libhexbl.a
	$(CC) -o $@ $(BENCH_CLI_OBJ) build/bench/libhexbl.a $(LDLIBS)
build/bench/%: bench/%.c $(wildcard bench/*.h) build/bench/libhexbl.a
	$(CC) -std=c11 -O3 -DNDEBUG $(WARN) -ffp-contract=off -D_POSIX_C_SOURCE=200809L -Isrc -Itables $(CFLAGS) -o $@ $< build/bench/libhexbl.a $(LDLIBS)

bench: build/bench/hexbl $(BENCH_BIN)
	@sh bench/run.sh build/bench

DIR ?= ../shared/corpus
bench-corpus: build/bench/hexbl
	@sh bench/corpus.sh build/bench/hexbl "$(DIR)" -- $(ARGS)

# The generator is a developer program: `make tables` rebuilds tables/ from scratch.
tables:
	@mkdir -p build/scripts
	$(CC) -std=c11 -O2 $(WARN) -o build/scripts/gen_disk_tables scripts/gen_disk_tables.c $(LDLIBS)
	./build/scripts/gen_disk_tables tables

# One-file library for embedding (README "Embedding"). dist/ is generated, not checked in.
AMALG_CCS ?= gcc clang
amalgamation:
	sh scripts/amalgamate.sh dist
	sh scripts/amalgamate_check.sh dist $(AMALG_CCS)

FUZZ_SECONDS ?= 60
fuzz:
	@sh tests/fuzz/run.sh $(FUZZ_SECONDS)

install: all
	install -d $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/lib $(DESTDIR)$(PREFIX)/include \
	  $(DESTDIR)$(PREFIX)/lib/pkgconfig
	install -m 755 $(BIN) $(DESTDIR)$(PREFIX)/bin/hexbl
	install -m 644 $(LIB) $(DESTDIR)$(PREFIX)/lib/libhexbl.a
	install -m 644 src/hexbl.h $(DESTDIR)$(PREFIX)/include/hexbl.h
	sed -e 's|@PREFIX@|$(PREFIX)|g' -e 's|@VERSION@|'"$$(sed -n 's/^#define HBL_VERSION_STRING "\(.*\)"/\1/p' src/hexbl.h)"'|' \
	  scripts/hexbl.pc.in > $(DESTDIR)$(PREFIX)/lib/pkgconfig/hexbl.pc

clean:
	rm -rf build

-include $(shell find build -name '*.d' 2>/dev/null)
