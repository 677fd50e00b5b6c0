# OctaWave developer commands. `make demo` sets everything up and runs the demo; `make test` tests.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
VENV42 := .venv42

.PHONY: demo test test-main test-42 test-blender build bench figures clean

$(VENV)/.installed: requirements.txt
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip
	$(VENV)/bin/python -m pip install --quiet -r requirements.txt
	touch $@

$(VENV42)/.installed: requirements-blender42.txt
	test -x $(VENV42)/bin/python || $(PYTHON) -m venv $(VENV42)
	$(VENV42)/bin/python -m pip install --quiet --upgrade pip
	$(VENV42)/bin/python -m pip install --quiet -r requirements-blender42.txt
	touch $@

demo: $(VENV)/.installed
	$(VENV)/bin/python -m headless demo

# The whole suite: Blender 5.0 module, the Blender 4.2 LTS module (the manifest's floor), then
# the operator and harness tests inside Debian 13's Blender 4.3.2 binary (needs root).
test: test-main test-42 test-blender

# pytest-xdist workers, whole test files each (module fixtures are built once): on this
# 2-core machine 3 workers beat 2, since the harness tests wait on their subprocesses.
WORKERS ?= 3
PYTEST := -m pytest -q -n $(WORKERS) --dist loadfile

test-main: $(VENV)/.installed
	$(VENV)/bin/python $(PYTEST)

# The 4.2 floor checks the operators and the harness against that Blender; the core tests (numpy
# only, and .venv42 has the same Python, numpy, scipy and PyWavelets as .venv) run in test-main.
test-42: $(VENV42)/.installed
	$(VENV42)/bin/python $(PYTEST) tests/blender tests/harness

test-blender: $(VENV)/.installed
	tools/debian_blender.sh

build: $(VENV)/.installed
	$(VENV)/bin/python tools/build_extension.py

bench: $(VENV)/.installed
	$(VENV)/bin/python -m headless.bench

# Every README picture: Workbench renders plus the codec and sequence benchmarks' plots.
figures: $(VENV)/.installed
	$(VENV)/bin/python -m headless render-figures

clean:
	rm -rf build out
