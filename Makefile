# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow bench sample clean

# The tested versions (constraints.txt) within the ranges of pyproject.toml, so that the
# demo and the suite run on the same packages everywhere.
$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/pcassoc run pipelines/delft_sample.toml
	$(BIN)/pcassoc run pipelines/street_sample.toml
	$(BIN)/pcassoc run pipelines/street_footprints.toml

# The suite runs on TEST_WORKERS processes (pytest-xdist), a test file to each: ~5 min on
# 2 cores against ~9 on one.  A fixed count, not one per core: the tests start process
# pools and Dask clusters of their own.
TEST_WORKERS ?= 2

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_lidar.py
	$(BIN)/python benchmarks/bench_link.py
	$(BIN)/python benchmarks/bench_tiles.py

# Regenerate the embedded sample scene (deterministic: same bytes of data each time).
sample: $(STAMP)
	$(BIN)/python samples/make_delft.py samples/delft
	$(BIN)/python samples/make_street.py samples/street

clean:
	rm -rf $(VENV) out .pytest_cache
