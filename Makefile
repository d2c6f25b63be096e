# Two commands do everything on a fresh machine (Debian 12, Python 3.11, PyPI reachable):
#   make demo   venv + pinned dependencies + colcon build, then the closed-loop demo
#   make test   the same set-up, then the whole test suite
#   make test-portable   the numeric tests again on the oldest x86 code paths (run by CI)
#   make benchmark   the same set-up, then the paper's comparison (BENCH_ARGS=--scaling ...)
#   make docs        the same set-up, then regenerate docs/ (the demo's figure, benchmark data)
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
# The venv is a ROS prefix of its own (share/ament_index lists the ROS wheels).
export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)
# DDS discovery stays on this machine unless the caller says otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
SETUP := source install/setup.bash

.PHONY: setup build demo test test-portable benchmark docs clean

$(VENV)/.installed: requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --disable-pip-version-check --quiet -r requirements.txt
	touch $@

setup: $(VENV)/.installed

build: setup
	$(VENV)/bin/colcon --log-base log build --base-paths . \
		--build-base build --install-base install --event-handlers console_direct-

demo: build
	$(SETUP) && install/scope_ros/lib/scope_ros/demo $(DEMO_ARGS)

test: build
	$(SETUP) && $(VENV)/bin/python -m pytest test $(PYTEST_ARGS)

# The numeric tests once more with numpy's, OpenBLAS's and numba's CPU dispatch pinned to the
# oldest x86-64 kernels (no AVX2, FMA3 or AVX-512): a tolerance that holds only on one machine's
# rounding fails here too (docs/testing.md).
PORTABLE_CPU := NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR" \
	OPENBLAS_CORETYPE=Sandybridge NUMBA_CPU_NAME=generic
test-portable: build
	$(SETUP) && $(PORTABLE_CPU) $(VENV)/bin/python -m pytest test -m numeric $(PYTEST_ARGS)

benchmark: build
	$(SETUP) && install/scope_ros/lib/scope_ros/benchmark $(BENCH_ARGS)

# Everything generated under docs/ (docs/method.md is written by hand).
docs: build
	$(SETUP) && install/scope_ros/lib/scope_ros/demo --output-dir output/docs-demo
	cp output/docs-demo/demo_plan.png docs/demo_plan.png
	$(SETUP) && install/scope_ros/lib/scope_ros/benchmark --scaling --output-dir docs/benchmark
	$(SETUP) && install/scope_ros/lib/scope_ros/benchmark --scaling-methods --output-dir docs/benchmark
	$(SETUP) && install/scope_ros/lib/scope_ros/benchmark --active-cones --output-dir docs/benchmark
	$(SETUP) && install/scope_ros/lib/scope_ros/benchmark --physical --output-dir docs/benchmark
	$(SETUP) && install/scope_ros/lib/scope_ros/benchmark --air --output-dir docs/benchmark

clean:
	rm -rf build install log output .pytest_cache
