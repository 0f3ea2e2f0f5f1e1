# MagHand developer commands. `make serve` and `make test` work on a fresh clone.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install serve demo test test-all lint typecheck firmware pytest pytest-slow pytest-fuzz \
	bench fuzz clean

install: $(STAMP)

$(STAMP): pyproject.toml setup.py $(wildcard estimator/_core/*.pyx estimator/_core/*.pxd)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The server on http://127.0.0.1:8000 with the simulated glove and SQLite in ./maghand-data.
serve: install
	$(BIN)/maghand serve

demo: install
	$(BIN)/python -m estimator.demo

# The fast tier: every behaviour in minutes. An unmarked test whose call takes over
# FAST_LIMIT seconds (its setup twice that) fails it; the slowest are listed at the end.
FAST_LIMIT ?= 8
test: install lint typecheck firmware pytest

# Everything CI runs: the fast tier, then the slow and accuracy tiers on both cores (real
# servers, PostgreSQL, Chromium, the wheel build, LSL; error thresholds), then every property
# with the full Hypothesis profile.
test-all: test pytest-slow pytest-fuzz

lint: install
	$(BIN)/ruff check .

typecheck: install
	$(BIN)/mypy

# The bracket firmware's host tests (gcc, sanitizers); `make -C firmware cross` needs Debian's
# gcc-arm-none-eabi and runs in .ci/run.
firmware:
	$(MAKE) -C firmware test

pytest: install
	$(BIN)/python -m pytest -q -m "not slow and not accuracy" --fast-limit=$(FAST_LIMIT) --durations=15

pytest-slow: install
	$(BIN)/python -m pytest -q -m "slow or accuracy" -n 2 --dist loadfile --durations=15

pytest-fuzz: install
	$(BIN)/python -m pytest -q --hypothesis-profile=full \
	    tests/estimator/test_fuzz_readers.py tests/firmware/test_protocol_vectors.py

bench: install
	$(BIN)/python bench/speed.py
	$(BIN)/python bench/stages.py
	$(BIN)/python bench/thesis_tables.py
	$(BIN)/python bench/pipeline.py
	$(BIN)/python bench/rows.py
	$(BIN)/python bench/observability.py
	$(BIN)/python bench/live.py
	$(BIN)/python bench/server_load.py

# Coverage-guided fuzzing of every reader and of the command line (issue 12), FUZZ_SECONDS
# split over the targets; each finding's input goes to bench/fuzz-findings/. Without an
# atheris wheel for this machine, bench/fuzz.py generates the inputs with Hypothesis instead.
FUZZ_SECONDS ?= 60

$(VENV)/.fuzz-installed: $(STAMP)
	$(BIN)/python -m pip install --quiet 'atheris>=2.3' || echo "atheris cannot be installed here: fuzzing with Hypothesis"
	touch $@

fuzz: install $(VENV)/.fuzz-installed
	$(BIN)/python bench/fuzz.py --seconds $(FUZZ_SECONDS)

clean:
	rm -rf $(VENV) build *.egg-info estimator/_core/*.c estimator/_core/*.so
	$(MAKE) -C firmware clean
