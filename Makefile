# tumbler: the two commands a new user needs are `make pipeline AR=2.5` and `make test`.
# Everything else (building, installing missing Debian packages) follows from them.
#
#   make pipeline AR=2.5 [PRESET=smoke]  simulate -> coarse-grain -> fit -> report, rerunning only
#                                        what is out of date; results in results/AR2.5[-smoke]/
#   make cg AR=2.5 CG_WIDTH=0.5          rerun the CG on the stored trajectory into its own folder
#   make fit AR=2.5 [FIT_LOSS=cauchy]    refit the stored fields (no simulation, no CG)
#   make report AR=2.5                   redraw the report from the stored outputs
#   make sweep ARS="0.1 0.5 1 2.5 4"     several runs (parallel with -j) and a cross-AR summary
#   make test                            unit + integration tests (no slow ones)
#   make test-all                        every test, the slow physics checks too
#   make test-sanitize                   the tests under AddressSanitizer + UBSan
#   make bench-sim AR=1                  simulator benchmark on the paper drum
#   make bench-kernels                   time per call of the spheroid pair kernels
#   make bench [BENCH_ARGS=--quick]      run time against error: regenerates docs/benchmarks.md
#   make build                           just build (Release)

AR ?= 1
PRESET ?= paper
JOBS ?= 2
BUILD ?= build
RESULTS ?= results
PY ?= /usr/bin/python3

SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c
.DELETE_ON_ERROR:
# Stage outputs reached through pattern rules are never deleted as "intermediate".
.SECONDARY:

.PHONY: all deps configure build test test-all test-sanitize pipeline sim cg fit report sweep \
        bench-sim bench-kernels clean FORCE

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

bench-sim: build
	$(BUILD)/bench/bench-sim --ar $(AR) --threads $(JOBS)

# Coarse-graining benchmark: 36 500 frames of the paper drum, all fields (docs/performance.md).
.PHONY: bench-cg
bench-cg: build
	$(BUILD)/bench/bench-cg --threads $(JOBS)

bench-kernels: build
	$(BUILD)/bench/bench-kernels

# The benchmark suite (bench/suite/README.md): measures, then rewrites docs/benchmarks.md and
# docs/benchmarks/*.png; inputs it simulates are cached in $(BUILD)/bench-cache/. BENCH_ARGS adds
# run.py options, e.g. BENCH_ARGS="--only cg_settings" or "--quick".
BENCH_ARGS ?=
.PHONY: bench
bench: build
	$(PY) bench/suite/run.py --build $(BUILD) --out docs $(BENCH_ARGS)

clean:
	rm -rf $(BUILD) build-sanitize

# ---------------------------------------------------------------------------------------------
# The pipeline (pipeline/README.md). A run folder results/AR<value>[-smoke]/ holds
#   trajectory.h5, checkpoint.h5, summary.json    the simulation
#   cg[-<tag>]/fields.h5, cg-summary.json, vti/   the coarse-grained fields (tag: the CG_* options)
#   fit[-<tag>]/fit.json, residuals.h5            the drag fit
#   report[-<tag>]/report.md, *.png               the figures
#   .make/                                        option stamps and completion stamps
# Each stage reruns when its inputs, its options (compared by content) or its binary change.

ifeq ($(filter $(PRESET),paper smoke),)
$(error PRESET=$(PRESET): allowed paper or smoke)
endif
SUFFIX_paper :=
SUFFIX_smoke := -smoke
SUFFIX := $(SUFFIX_$(PRESET))
RUN := $(RESULTS)/AR$(AR)$(SUFFIX)

# Scene presets; SIM_SET adds overrides (e.g. SIM_SET="--set seed=2").
SIM_ARGS_paper :=
SIM_ARGS_smoke := --set drum.radius=6 --set drum.n_spheres=80 --set drum.n_spheroids=80 \
                  --set drum.rotations=0.5 --set drum.output_rotations=0.1
SIM_SET ?=
# Threads per simulation: JOBS, or 1 under `make -jN` (a sweep runs several simulations at once;
# two 2-thread runs on 2 cores spin in OpenMP barriers and slow down 50-fold, measured).
SIM_THREADS ?= $(if $(filter -j%,$(MAKEFLAGS)),1,$(JOBS))
preset_of = $(if $(filter %-smoke,$1),smoke,paper)
ar_of = $(patsubst %-smoke,%,$1)

# CG options: pipeline/cg.toml (CG_CONFIG), then each CG_* variable overrides one tumbler-cg key;
# the variables given (and another CG_CONFIG) name the folder, e.g. cg-width0.5/.
CG_DEFAULT_CONFIG := pipeline/cg.toml
CG_CONFIG ?= $(CG_DEFAULT_CONFIG)
CG_VARS := CG_T_START:window.t_start CG_T_END:window.t_end CG_STRIDE:stride CG_NX:grid.nx \
           CG_NZ:grid.nz CG_KERNEL:kernel.type CG_WIDTH:kernel.width CG_COORDINATES:coordinates \
           CG_FIELDS:fields CG_BLOCKS:blocks
cg_var = $(word 1,$(subst :, ,$1))
cg_key = $(word 2,$(subst :, ,$1))
CG_ARGS := -c $(CG_CONFIG) $(foreach v,$(CG_VARS),$(if $($(call cg_var,$v)),--set $(call cg_key,$v)=$($(call cg_var,$v))))
tag_word = $(shell echo '$(subst CG_,,$(call cg_var,$1))$($(call cg_var,$1))' | tr 'A-Z,/' 'a-z+_' | tr -d "_ '\"")
CG_TAG := $(subst $(eval) ,-,$(strip $(foreach v,$(CG_VARS),$(if $($(call cg_var,$v)),$(call tag_word,$v))) \
          $(if $(filter-out $(CG_DEFAULT_CONFIG),$(CG_CONFIG)),$(basename $(notdir $(CG_CONFIG))))))
CG_NAME := cg$(if $(CG_TAG),-$(CG_TAG))
FIT_NAME := fit$(if $(CG_TAG),-$(CG_TAG))
REPORT_NAME := report$(if $(CG_TAG),-$(CG_TAG))

# Fit options.
FIT_LOSS ?= huber
FIT_LOSS_SCALE ?= 1.345
FIT_BOOTSTRAP ?= 200
FIT_SEED ?= 1
FIT_ARGS := --loss $(FIT_LOSS) --loss-scale $(FIT_LOSS_SCALE) --bootstrap $(FIT_BOOTSTRAP) --seed $(FIT_SEED)

SIM_BIN := $(BUILD)/simulator/tumbler-sim
CG_BIN := $(BUILD)/cgtool/tumbler-cg
FIT_BIN := $(BUILD)/fit/tumbler-fit

# `make cg`, `make fit`, `make report` do not rerun the stages before them ("frozen" stages only
# have to exist), so a CG rerun never resimulates and a refit never recoarse-grains.
STAGES := sim cg fit report
first_goal := $(firstword $(foreach s,$(STAGES),$(filter $s,$(MAKECMDGOALS))))
FROZEN := $(if $(filter cg,$(first_goal)),sim,$(if $(filter fit,$(first_goal)),sim cg,$(if $(filter report,$(first_goal)),sim cg fit)))
frozen = $(filter $1,$(FROZEN))
define missing_stage
	@test -e $@ || { echo "pipeline: $@ is missing; run the earlier stages first: make pipeline AR=$(call ar_of,$*)$(if $(filter %-smoke,$*), PRESET=smoke)$(if $(CG_TAG), with the same CG_* options)" >&2; exit 2; }
endef

# The binaries, each built on demand; flock keeps two builds (make -j) out of one build folder at
# the same time, and the build runs outside this make's job server. A no-op build prints nothing,
# so an up-to-date pipeline run is silent.
$(SIM_BIN) $(CG_BIN) $(FIT_BIN): FORCE | $(BUILD)/CMakeCache.txt
	@flock $(BUILD)/.pipeline-build.lock env -u MAKEFLAGS -u MFLAGS -u MAKELEVEL \
	  cmake --build $(BUILD) --target $(notdir $@) -j $(JOBS) 2>&1 \
	  | { grep -v -E '^\[ *[0-9]+%\] Built target|^g?make(\[[0-9]+\])?: ' || true; }

# Option stamps: rewritten only when their content changes, so make's time stamps see changes.
write_if_changed = mkdir -p $(@D) && echo '$(strip $1)' > $@.tmp && { cmp -s $@.tmp $@ && rm $@.tmp || mv $@.tmp $@; }
$(RESULTS)/AR%/.make/sim.opts: FORCE
	@$(call write_if_changed,--ar $(call ar_of,$*) $(SIM_ARGS_$(call preset_of,$*)) $(SIM_SET))
$(RESULTS)/AR%/.make/$(CG_NAME).opts: FORCE
	@$(call write_if_changed,$(CG_ARGS))
$(RESULTS)/AR%/.make/$(FIT_NAME).opts: FORCE
	@$(call write_if_changed,$(FIT_ARGS))

# Simulate. An interrupted run (checkpoint.h5, same options and binary) is resumed; otherwise the
# run starts afresh on purpose (its options or the binary changed), hence --force.
ifneq ($(call frozen,sim),)
$(RESULTS)/AR%/.make/sim.done:
	$(missing_stage)
else
$(RESULTS)/AR%/.make/sim.done: $(RESULTS)/AR%/.make/sim.opts $(SIM_BIN)
	@echo "pipeline: simulate AR$* ($$(cat $<))"
	@{ cat $<; stat -c %Y $(SIM_BIN); } > $(@D)/sim.attempt.new
	@if [ -e $(RESULTS)/AR$*/checkpoint.h5 ] && cmp -s $(@D)/sim.attempt.new $(@D)/sim.attempt; then \
	  echo "pipeline: resuming the interrupted run in $(RESULTS)/AR$*"; \
	  $(SIM_BIN) --resume -j $(SIM_THREADS) -o $(RESULTS)/AR$*; \
	else \
	  mv $(@D)/sim.attempt.new $(@D)/sim.attempt; \
	  $(SIM_BIN) $$(cat $<) -j $(SIM_THREADS) -o $(RESULTS)/AR$* --force; \
	fi
	@rm -f $(@D)/sim.attempt.new
	@touch $@
endif

# Coarse-grain.
ifneq ($(call frozen,cg),)
$(RESULTS)/AR%/.make/$(CG_NAME).done:
	$(missing_stage)
else
$(RESULTS)/AR%/.make/$(CG_NAME).done: $(RESULTS)/AR%/.make/$(CG_NAME).opts $(CG_BIN) $(CG_CONFIG) \
                                      $(RESULTS)/AR%/.make/sim.done
	@echo "pipeline: coarse-grain AR$* into $(CG_NAME)/ ($$(cat $<))"
	$(CG_BIN) $(RESULTS)/AR$*/trajectory.h5 -o $(RESULTS)/AR$*/$(CG_NAME) $$(cat $<) -j $(JOBS)
	@touch $@
endif

# Fit.
ifneq ($(call frozen,fit),)
$(RESULTS)/AR%/$(FIT_NAME)/fit.json:
	$(missing_stage)
else
$(RESULTS)/AR%/$(FIT_NAME)/fit.json: $(RESULTS)/AR%/.make/$(FIT_NAME).opts $(FIT_BIN) \
                                     $(RESULTS)/AR%/.make/$(CG_NAME).done
	@echo "pipeline: fit AR$* ($(CG_NAME)/fields.h5 -> $(FIT_NAME)/)"
	$(FIT_BIN) $(RESULTS)/AR$*/$(CG_NAME)/fields.h5 -o $(@D) $$(cat $<)
endif

# Report.
$(RESULTS)/AR%/$(REPORT_NAME)/report.md: $(RESULTS)/AR%/$(FIT_NAME)/fit.json $(RESULTS)/AR%/.make/$(CG_NAME).done \
                                         $(RESULTS)/AR%/.make/sim.done pipeline/report.py
	@echo "pipeline: report AR$* -> $(REPORT_NAME)/"
	$(PY) pipeline/report.py --fields $(RESULTS)/AR$*/$(CG_NAME)/fields.h5 \
	  --cg-summary $(RESULTS)/AR$*/$(CG_NAME)/cg-summary.json --fit $(RESULTS)/AR$*/$(FIT_NAME) \
	  --trajectory $(RESULTS)/AR$*/trajectory.h5 --sim-summary $(RESULTS)/AR$*/summary.json \
	  --title "AR = $(call ar_of,$*)$(if $(filter %-smoke,$*), (smoke))$(if $(CG_TAG), $(CG_TAG))" -o $(@D)

pipeline: $(RUN)/$(REPORT_NAME)/report.md
sim: $(RUN)/.make/sim.done
cg: $(RUN)/.make/$(CG_NAME).done
fit: $(RUN)/$(FIT_NAME)/fit.json
report: $(RUN)/$(REPORT_NAME)/report.md

# Sweep: every AR's pipeline (in parallel with -j), then the cross-AR summary.
ARS ?= 0.1 0.5 1 2.5 4
SWEEP_DIR := $(RESULTS)/sweep$(SUFFIX)$(if $(CG_TAG),-$(CG_TAG))
SWEEP_RUNS := $(foreach a,$(ARS),$(RESULTS)/AR$(a)$(SUFFIX))
$(SWEEP_DIR)/.ars: FORCE
	@$(call write_if_changed,$(ARS))
$(SWEEP_DIR)/summary.md: $(foreach r,$(SWEEP_RUNS),$r/$(REPORT_NAME)/report.md) $(SWEEP_DIR)/.ars \
                         pipeline/sweep_report.py
	$(PY) pipeline/sweep_report.py -o $(SWEEP_DIR) --cg $(CG_NAME) --fit $(FIT_NAME) \
	  $(foreach a,$(ARS),$(a)=$(RESULTS)/AR$(a)$(SUFFIX))
sweep: $(SWEEP_DIR)/summary.md
