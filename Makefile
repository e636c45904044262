# `make demo` and `make test` create .venv on first use (see README Quickstart).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test bench clean

$(BIN)/corrugation: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

demo: $(BIN)/corrugation
	$(BIN)/corrugation reproduce

test: $(BIN)/corrugation
	$(BIN)/python -m pytest -q

bench: $(BIN)/corrugation
	$(BIN)/python benchmarks/bench_simulator.py

clean:
	rm -rf $(VENV) reports/*.png
