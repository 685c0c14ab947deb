# tetcontact: `make demo` runs the paper's two-balls example, `make test` the test suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: demo test test-all validate bench bench-smoke lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $@

demo: $(VENV)/.installed
	$(BIN)/tetcontact run examples/two_balls.toml -o results/two_balls --overwrite

test: $(VENV)/.installed
	$(BIN)/python -m pytest

test-all: $(VENV)/.installed
	$(BIN)/python -m pytest -m ''

validate: $(VENV)/.installed
	$(BIN)/tetcontact validate -o docs --overwrite

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/run.py

bench-smoke: $(VENV)/.installed
	$(BIN)/python benchmarks/run.py --smoke --out $${TMPDIR:-/tmp}/tetcontact-bench-smoke.json

lint: $(VENV)/.installed
	$(BIN)/python -m pip install -q ruff
	$(BIN)/ruff check src tests benchmarks

clean:
	rm -rf $(VENV) results build src/*.egg-info
