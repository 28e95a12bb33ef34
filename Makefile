# Thin wrapper over CMake + Ninja so the README's commands stay short.
BUILD ?= build
CMAKE_FLAGS ?= -DCMAKE_BUILD_TYPE=Release
JOBS ?= $(shell nproc)

.PHONY: all configure build test demo demo-cli bench format clean

all: build

$(BUILD)/build.ninja:
	cmake -S . -B $(BUILD) -G Ninja $(CMAKE_FLAGS)

configure: $(BUILD)/build.ninja

build: configure
	cmake --build $(BUILD) -j $(JOBS)

# The unit and integration suite (what CI runs).
test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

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
