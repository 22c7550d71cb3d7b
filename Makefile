# Set-up and everyday commands. Only Python (>= 3.11) is needed on the machine.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
DOCS_STAMP := $(VENV)/.installed-docs-stamp
EXTRAS ?= test,sim,dask,hardware,explore-test

.PHONY: demo test test-slow test-all bench docs clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[$(EXTRAS)]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/omegaturn simulate examples/omega_turn.json --frames demo_out/omega_turn_frames.png --save demo_out/omega_turn.json
	@echo "wrote demo_out/omega_turn_frames.png and demo_out/omega_turn.json"

# Two tiers. `make test` runs every test not marked slow, in one pytest-xdist worker per core (at
# most 4; override: make test TEST_WORKERS=3): these tests compute rather than wait, and on the
# 2-core machine 2 workers took 62 s where 3 took 70 s (docs/development.md). `make test-slow`
# runs the tests marked slow (each says why: it starts a browser, a Dask cluster, interrupted
# subprocesses or the real-time servo emulator, fuzzes, or runs whole studies), one worker more
# than the cores, since much of that tier waits. CI runs both; `make test-all` runs both here.
CORES := $(shell $(PY) -c "import os; print(len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else os.cpu_count() or 1)" 2>/dev/null || echo 2)
TEST_WORKERS ?= $(shell echo $$(( $(CORES) < 4 ? $(CORES) : 4 )))
SLOW_WORKERS ?= $(shell echo $$(( $(CORES) + 1 < 4 ? $(CORES) + 1 : 4 )))
# Bytecode is written even where PYTHONDONTWRITEBYTECODE is set: every worker collects the whole
# suite, and without pytest's cached assertion rewrites and the package's .pyc files collection
# alone costs each worker about 10 s more CPU (the files go to __pycache__, git-ignored, where
# numba's kernel cache already lives).
test: $(STAMP)
	env -u PYTHONDONTWRITEBYTECODE $(BIN)/python -m pytest -n $(TEST_WORKERS) -m "not slow"
	@echo "(the tests marked slow are not in make test: make test-slow runs them, CI runs both)"

test-slow: $(STAMP)
	env -u PYTHONDONTWRITEBYTECODE $(BIN)/python -m pytest -n $(SLOW_WORKERS) -m slow

test-all: test test-slow

# The documentation site: static HTML in docs/_build/html (open docs/_build/html/index.html).
# Warnings are errors: a broken cross-reference, an undocumented public parameter or a failing
# tutorial fails the build.
$(DOCS_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -m pip install -q -e ".[docs,$(EXTRAS)]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	MPLBACKEND=Agg $(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html
	@echo "wrote docs/_build/html/index.html"

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_quasistatic.py

clean:
	rm -rf $(VENV) demo_out .pytest_cache docs/_build docs/tutorials_gen docs/api/generated docs/sg_execution_times.rst
