# The README's two commands:
#   make demo   installs what is missing, builds, renders the default synthetic sea (images,
#               ground-truth NetCDF, previews) to out/demo, reconstructs it with SGBM
#               (out/demo_sgbm/eta.nc) and prints the metrics against the ground truth
#   make test   installs what is missing, builds, runs all C++ (ctest) and Python (pytest) tests
BUILD ?= build
JOBS  ?= $(shell nproc)
# Debian's python3 (sees the python3-* packages); the python3 first on PATH may not.
PYTHON ?= /usr/bin/python3
DEMO_OUT ?= out/demo

.PHONY: all deps build test demo bench clean

all: build

deps:
	bash scripts/install-deps.sh

$(BUILD)/CMakeCache.txt:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release

build: deps $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j $(JOBS)

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)
	WHVS_BIN=$(CURDIR)/$(BUILD)/apps/whvs/whvs $(PYTHON) -m pytest -q python/tests

demo: build
	$(BUILD)/apps/whvs/whvs synth --preset default --frames 4 --fps 4 --out $(DEMO_OUT) --overwrite
	$(BUILD)/apps/whvs/whvs reconstruct $(DEMO_OUT) --out $(DEMO_OUT)_sgbm --overwrite \
	  --grid-like $(DEMO_OUT)/gt/eta.nc --write-disparity
	$(BUILD)/apps/whvs/whvs eval $(DEMO_OUT)_sgbm --truth $(DEMO_OUT)

bench: build
	$(BUILD)/bench/whvs_bench_render
	$(BUILD)/bench/whvs_bench_reconstruct

clean:
	rm -rf $(BUILD)
