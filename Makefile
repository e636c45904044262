# `make demo` and `make test` create .venv on first use (see README Quickstart).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test test-long bench bench-simulator bench-rig bench-ingest bench-detector bench-road bench-nightly bench-load clean

$(BIN)/corrugation: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

demo: $(BIN)/corrugation
	$(BIN)/corrugation demo --home reports/demo

# The longest generated runs (marker `long`: the kill -9 trials, the deep Hypothesis
# twins) are left out of `make test` to keep it near 10 minutes; `make test-long`
# runs only them, and CI (.ci/run) runs both.
test: $(BIN)/corrugation
	$(BIN)/python -m pytest -q -m "not long"

test-long: $(BIN)/corrugation
	$(BIN)/python -m pytest -q -m long

bench: bench-simulator bench-rig bench-ingest bench-detector bench-road bench-nightly

bench-simulator: $(BIN)/corrugation
	$(BIN)/python benchmarks/bench_simulator.py

bench-rig: $(BIN)/corrugation
	$(BIN)/python benchmarks/bench_rig.py

bench-ingest: $(BIN)/corrugation
	$(BIN)/python benchmarks/bench_ingest.py

bench-detector: $(BIN)/corrugation
	$(BIN)/python benchmarks/bench_detector.py

bench-road: $(BIN)/corrugation
	$(BIN)/python benchmarks/bench_road.py

bench-nightly: $(BIN)/corrugation
	$(BIN)/python benchmarks/bench_nightly.py

# A 120-night, 100,800-frame season backfill: about 25 min and 7 GB of temporary
# frames, so not part of `make bench`.
bench-load: $(BIN)/corrugation
	$(BIN)/python benchmarks/bench_load.py

clean:
	rm -rf $(VENV) reports/*.png
