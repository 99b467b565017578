# The two commands of the README: `make demo` and `make test`.
# Both install missing Debian packages, configure and build (Release, parallel), then run.
MAKEFLAGS += --no-print-directory
BUILD ?= build
JOBS  ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps deps-demo configure build test demo bench clean

all: build

deps:
	@scripts/install-deps.sh

deps-demo:
	@scripts/install-deps.sh --with-demo

configure:
	@cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release --log-level=WARNING $(CMAKE_FLAGS)

build: deps configure
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

demo: deps-demo configure
	@cmake --build $(BUILD) -j $(JOBS) --target rbs
	@$(BUILD)/cli/rbs demo

bench: deps
	@cmake -S . -B $(BUILD)-bench -DCMAKE_BUILD_TYPE=Release -DRBS_BUILD_BENCHMARKS=ON --log-level=WARNING
	@cmake --build $(BUILD)-bench -j $(JOBS)

clean:
	@rm -rf $(BUILD) $(BUILD)-bench
