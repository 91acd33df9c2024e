# servoctc: `make run` and `make test` set everything up on a fresh machine.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP    := $(VENV)/.servoctc-installed
DEVSTAMP := $(VENV)/.servoctc-dev-installed
OUT ?= out/paper

.PHONY: run test lint format bench clean browser docs

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(DEVSTAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev,mujoco]"
	touch $@ $(STAMP)

## run: install and run the built-in paper scenario, results in $(OUT)
run: $(STAMP)
	$(BIN)/servoctc run --out $(OUT)

## test: install the dev and mujoco extras (and the browser test's chromium + playwright-core), lint, check the layers, test
test: $(DEVSTAMP) browser
	$(BIN)/ruff check src tests benchmarks docs examples
	$(BIN)/lint-imports
	$(BIN)/sphinx-build -b html -W --keep-going -q docs docs/_build/html
	$(BIN)/python -m pytest

lint: $(DEVSTAMP)
	$(BIN)/ruff check src tests benchmarks docs examples
	$(BIN)/lint-imports

format: $(DEVSTAMP)
	$(BIN)/ruff format src tests benchmarks docs examples

## bench: per-step timings of the controller and the plant (not a test)
bench: $(STAMP)
	$(BIN)/python benchmarks/bench_paper.py

## docs: the documentation site (API, guides, CLI, executed examples) in docs/_build/html
docs: $(DEVSTAMP)
	$(BIN)/sphinx-build -b html docs docs/_build/html
	@echo "open docs/_build/html/index.html"

## browser: Debian's chromium (apt-get, if root/sudo) and playwright-core (npm) into .node/
browser:
	@bash tests/browser/setup.sh

clean:
	rm -rf $(VENV) .node out .pytest_cache .ruff_cache .hypothesis docs/_build docs/api docs/cli docs/gallery
