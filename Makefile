# The two commands of the README: `make demo` and `make test`.
# Both install missing Debian packages, configure and build (Release, parallel), then run.
MAKEFLAGS += --no-print-directory
BUILD ?= build
JOBS  ?= $(shell nproc)
CMAKE_FLAGS ?=
# Unity builds (CMake's CMAKE_UNITY_BUILD: a target's sources compiled a few at a time as one
# file) cut a clean build to about half its time; UNITY=OFF builds file by file, which is
# faster when only a file or two changed.
UNITY ?= ON
# A new build directory gets Ninja (it starts a target's compiles before the targets it links
# are linked, which Make's generator does not); an existing one keeps its generator.
generator = $(if $(wildcard $(1)/CMakeCache.txt),,-G Ninja)

.PHONY: all deps deps-demo configure build test demo bench clean deps-sanitize configure-sanitize sanitize fuzz

all: build

deps:
	@scripts/install-deps.sh

deps-demo:
	@scripts/install-deps.sh --with-demo

configure:
	@cmake -S . -B $(BUILD) $(call generator,$(BUILD)) -DCMAKE_BUILD_TYPE=Release \
	  -DCMAKE_UNITY_BUILD=$(UNITY) --log-level=WARNING $(CMAKE_FLAGS)

build: deps configure
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

demo: deps-demo configure
	@cmake --build $(BUILD) -j $(JOBS) --target rbs
	@$(BUILD)/cli/rbs demo

bench: deps
	@cmake -S . -B $(BUILD)-bench $(call generator,$(BUILD)-bench) -DCMAKE_BUILD_TYPE=Release \
	  -DRBS_BUILD_BENCHMARKS=ON -DCMAKE_UNITY_BUILD=$(UNITY) --log-level=WARNING
	@cmake --build $(BUILD)-bench -j $(JOBS)

# ASan + UBSan (clang, -O1) build of everything, the fuzz targets included (docs/fuzzing.md):
# `make sanitize` runs the whole test suite in it, `make fuzz` each fuzz target for FUZZ_SECONDS
# on the committed corpus (fuzz/corpus/), FUZZ_JOBS targets at a time. The Python module is left
# out of this build (an ASan runtime cannot be loaded into an uninstrumented python3).
SAN_BUILD    ?= build-sanitize
FUZZ_SECONDS ?= 60
FUZZ_JOBS    ?= 2
SAN_ENV = ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:detect_stack_use_after_return=0 \
          UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
          LSAN_OPTIONS=suppressions=$(CURDIR)/scripts/lsan.supp:print_suppressions=0

deps-sanitize:
	@scripts/install-deps.sh --with-sanitize

configure-sanitize:
	@cmake -S . -B $(SAN_BUILD) $(call generator,$(SAN_BUILD)) -DCMAKE_BUILD_TYPE=Release \
	  "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG" \
	  -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang -DRBS_BUILD_FUZZERS=ON \
	  -DRBS_BUILD_PYTHON=OFF -DCMAKE_UNITY_BUILD=$(UNITY) --log-level=WARNING $(CMAKE_FLAGS)

sanitize: deps deps-sanitize configure-sanitize
	@cmake --build $(SAN_BUILD) -j $(JOBS)
	@cd $(SAN_BUILD) && $(SAN_ENV) ctest --output-on-failure -j $(JOBS)

fuzz: deps deps-sanitize configure-sanitize
	@cmake --build $(SAN_BUILD) -j $(JOBS) --target rbs_fuzzers
	@$(SAN_ENV) scripts/fuzz.sh --build $(SAN_BUILD) --seconds $(FUZZ_SECONDS) --jobs $(FUZZ_JOBS)

clean:
	@rm -rf $(BUILD) $(BUILD)-bench $(SAN_BUILD)
