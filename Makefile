# tumbler: the two commands a new user needs are `make pipeline AR=2.5` and `make test`.
# Everything else (building, installing missing Debian packages) follows from them.
#
#   make pipeline AR=1 [PRESET=smoke]   simulate the drum (cgtool and fit join in later issues)
#   make test                           unit + integration tests (no slow ones)
#   make test-all                       every test, the slow physics checks too
#   make test-sanitize                  the tests under AddressSanitizer + UBSan
#   make bench-sim AR=1                 simulator benchmark on the paper drum
#   make bench-kernels                  time per call of the spheroid pair kernels
#   make build                          just build (Release)

AR ?= 1
PRESET ?= paper
JOBS ?= 2
BUILD ?= build
RESULTS ?= results

.PHONY: all deps configure build test test-all test-sanitize pipeline bench-sim bench-kernels clean

all: build

deps:
	@scripts/deps.sh

$(BUILD)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release

configure: $(BUILD)/CMakeCache.txt

build: deps configure
	cmake --build $(BUILD) -j $(JOBS)

test: build
	cd $(BUILD) && ctest -LE slow --output-on-failure -j $(JOBS) --timeout 600

test-all: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

test-sanitize: deps
	cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=Sanitize
	cmake --build build-sanitize -j $(JOBS)
	cd build-sanitize && ctest -LE slow --output-on-failure -j $(JOBS) --timeout 1800

# The simulator stage of the pipeline; results/AR<value>/ holds trajectory.h5, summary.json.
SIM_ARGS_paper :=
SIM_ARGS_smoke := --set drum.radius=6 --set drum.n_spheres=80 --set drum.n_spheroids=80 \
                  --set drum.rotations=0.5 --set drum.output_rotations=0.1
pipeline: build
	$(BUILD)/simulator/tumbler-sim --ar $(AR) $(SIM_ARGS_$(PRESET)) -o $(RESULTS)/AR$(AR)$(if $(filter smoke,$(PRESET)),-smoke,)

bench-sim: build
	$(BUILD)/bench/bench-sim --ar $(AR) --threads $(JOBS)

bench-kernels: build
	$(BUILD)/bench/bench-kernels

clean:
	rm -rf $(BUILD) build-sanitize
