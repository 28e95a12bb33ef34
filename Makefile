# Thin wrapper over CMake + Ninja so the README's commands stay short.
BUILD ?= build
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release
JOBS ?= $(shell nproc)

.PHONY: all configure build test test-asan fuzz demo demo-cli bench format clean

all: build

$(BUILD)/build.ninja:
	cmake -S . -B $(BUILD) -G Ninja $(CMAKE_FLAGS)

configure: $(BUILD)/build.ninja

build: configure
	cmake --build $(BUILD) -j $(JOBS)

# The unit and integration suite (what CI runs).
test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

# The unit suite built with AddressSanitizer + UndefinedBehaviorSanitizer (g++) in build-asan:
# any sanitizer report aborts the test that triggered it, and every report (the test binaries'
# and their nbflip/nbflipd children's) lands in build-asan/sanitizer-reports and fails the run
# (scripts/test-asan.sh). Tests labelled no-asan are skipped and listed (tests/NoAsanTests.cmake
# says why each is).
ASAN_BUILD ?= build-asan
ASAN_CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release -DNBFLIP_RELEASE_OPT=-O1 \
	-DNBFLIP_SANITIZE=address,undefined -DNBFLIP_BUILD_BENCHMARKS=OFF
test-asan:
	cmake -S . -B $(ASAN_BUILD) -G Ninja $(ASAN_CMAKE_FLAGS)
	cmake --build $(ASAN_BUILD) -j $(JOBS)
	scripts/test-asan.sh $(ASAN_BUILD) $(JOBS)

# libFuzzer targets (fuzz/) built with clang under ASan + UBSan in build-fuzz, each run for
# FUZZ_SECONDS (FUZZ_TARGETS: a subset); prints executions, coverage and findings per target.
# Not part of make test: the suite replays fuzz/corpus and tests/regression with the normal build.
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 60
FUZZ_TARGETS ?=
fuzz:
	cmake -S . -B $(FUZZ_BUILD) -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
	  -DCMAKE_BUILD_TYPE=Release -DNBFLIP_RELEASE_OPT=-O1 -DNBFLIP_SANITIZE=address,undefined \
	  -DNBFLIP_BUILD_FUZZERS=ON -DNBFLIP_BUILD_TESTS=OFF -DNBFLIP_BUILD_BENCHMARKS=OFF \
	  -DNBFLIP_BUILD_SERVER=OFF
	cmake --build $(FUZZ_BUILD) -j $(JOBS) --target $(if $(FUZZ_TARGETS),$(addprefix fuzz_,$(FUZZ_TARGETS)),fuzzers)
	scripts/fuzz.sh $(FUZZ_BUILD) $(FUZZ_SECONDS) $(FUZZ_TARGETS)

# The main job end to end: nbflipd on its embedded store, the example dam break submitted by the
# Python client (progress bar), every frame downloaded into out/dam_break, the daemon stopped.
demo: build
	scripts/demo.sh $(BUILD)

# The same scene through the CLI instead of the daemon.
demo-cli: build
	$(BUILD)/cli/nbflip run client_examples/scenes/dam_break.json --out out/dam_break_cli

# Google Benchmarks, one table (BENCH_FLAGS=--quick: 64^3 only).
bench: build
	scripts/bench.sh $(BUILD) $(BENCH_FLAGS)

format:
	find solver server cli tests benchmarks -name '*.cpp' -o -name '*.h' | xargs clang-format -i

clean:
	rm -rf $(BUILD)
