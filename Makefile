# The README's two commands:
#   make demo   installs what is missing, builds, renders the default synthetic sea (images,
#               ground-truth NetCDF, previews) to out/demo, reconstructs it with SGBM
#               (out/demo_sgbm/eta.nc), prints the metrics against the ground truth, analyses a
#               longer ground-truth record of the same sea (spectrum, velocities) and ends with
#               the figure report out/demo_report/index.html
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
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DPython_EXECUTABLE=$(PYTHON)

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
	@# Fig. 4 and 6 need minutes of record: a ground-truth-only record of the same sea (no images,
	@# 256 frames at 2 Hz on a 0.5 m grid), its spectrum and its velocities against the exact ones.
	$(BUILD)/apps/whvs/whvs synth --preset default --scene data/demo/sea.json --no-images --frames 256 --fps 2 \
	  --out $(DEMO_OUT)_sea --overwrite --quiet
	$(BUILD)/apps/whvs/whvs spectrum $(DEMO_OUT)_sea/gt/eta.nc --out $(DEMO_OUT)_sea_spectrum --segment 64 --overwrite
	$(BUILD)/apps/whvs/whvs velocity $(DEMO_OUT)_sea/gt/eta.nc --out $(DEMO_OUT)_sea_velocity --truth $(DEMO_OUT)_sea \
	  --linear --fit-level mean --figures 0 --overwrite --quiet
	WHVS_PYTHON=$(PYTHON) $(BUILD)/apps/whvs/whvs report $(DEMO_OUT)_sgbm $(DEMO_OUT)_sea_spectrum \
	  $(DEMO_OUT)_sea_velocity --out $(DEMO_OUT)_report

bench: build
	$(BUILD)/bench/whvs_bench_render
	$(BUILD)/bench/whvs_bench_reconstruct

clean:
	rm -rf $(BUILD)
