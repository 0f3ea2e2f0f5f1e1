# MagHand developer commands. `make serve` and `make test` work on a fresh clone.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install serve demo test lint typecheck firmware pytest bench fuzz clean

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

test: install lint typecheck firmware pytest

lint: install
	$(BIN)/ruff check .

typecheck: install
	$(BIN)/mypy

# The bracket firmware's host tests (gcc, sanitizers); `make -C firmware cross` needs Debian's
# gcc-arm-none-eabi and runs in .ci/run.
firmware:
	$(MAKE) -C firmware test

pytest: install
	$(BIN)/python -m pytest -q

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
