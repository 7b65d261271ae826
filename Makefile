# Two commands matter: `make run` and `make test`. Both create .venv when needed
# and install what uv.lock pins, from its exports in requirements/ (plain pip,
# every file checked against its hash). `make lock` updates both.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip install --quiet
# The tree itself, on top of the locked set: its dependencies and its build
# backend (the `build` group) are already there.
PIP_TREE := $(PIP) --no-deps --no-build-isolation -e ./client -e .
STAMP_RUN  := $(VENV)/.installed-run
STAMP_TEST := $(VENV)/.installed-test
STAMP_BENCH := $(VENV)/.installed-bench
STAMP_DOCS := $(VENV)/.installed-docs
SOURCES := pyproject.toml client/pyproject.toml uv.lock

.PHONY: run test lint typecheck pytest chromium redis schemas bench paper soak fuzz lock venv container-test clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP_RUN): $(SOURCES) requirements/run.txt | $(BIN)/python
	$(PIP) --require-hashes --requirement requirements/run.txt
	$(PIP_TREE)
	touch $@

$(STAMP_TEST): $(SOURCES) requirements/test.txt | $(BIN)/python
	$(PIP) --require-hashes --requirement requirements/test.txt
	$(PIP_TREE)
	touch $@ $(STAMP_RUN)

$(STAMP_BENCH): $(SOURCES) requirements/bench.txt | $(BIN)/python
	$(PIP) --require-hashes --requirement requirements/bench.txt
	$(PIP_TREE)
	touch $@ $(STAMP_TEST) $(STAMP_RUN)

$(STAMP_DOCS): $(SOURCES) requirements/docs.txt | $(BIN)/python
	$(PIP) --require-hashes --requirement requirements/docs.txt
	$(PIP_TREE)
	touch $@ $(STAMP_RUN)

run: $(STAMP_RUN)
	$(BIN)/cpgm serve

lint: $(STAMP_TEST)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP_TEST)
	$(BIN)/mypy

pytest: $(STAMP_TEST) chromium redis
	$(BIN)/pytest

# Debian's chromium for the viewer's browser tests (installed when missing, as root).
chromium:
	scripts/ensure-chromium

# Debian's redis-server for the shared-store tests (installed when missing, as root);
# tests start their own servers on loopback ports, never the package's service.
redis:
	scripts/ensure-redis

test: lint typecheck pytest

schemas: $(STAMP_RUN)
	$(BIN)/python -m service.schemas schemas

bench: $(STAMP_BENCH)
	$(BIN)/python -m benchmarks

# docs/paper.md, its figures and tables.json: the paper's experiments re-run.
paper: $(STAMP_DOCS)
	$(BIN)/python -m paper

# A bounded soak of a real `cpgm serve` (not part of `make test`): mixed HTTP and
# zenoh load with faults and bad inputs; fails on RSS growth, a 5xx other than
# OVERLOADED, or a request left unanswered. SOAK_S=600 make soak runs longer.
SOAK_S ?= 180
soak: $(STAMP_TEST)
	$(BIN)/python -m tests.reliability.soak --duration $(SOAK_S) $(SOAK_FLAGS)

# The fuzzer of tests/reliability/test_fuzz.py (90 s in make test), for longer: every
# HTTP route from the OpenAPI document and hostile map files against a real `cpgm serve`;
# fails on a 5xx, a missing reply, a slow /healthz or RSS over its budget.
# FUZZ_S=3600 make fuzz runs an hour.
FUZZ_S ?= 600
fuzz: $(STAMP_TEST)
	$(BIN)/python -m tests.reliability.fuzz --duration $(FUZZ_S) $(FUZZ_FLAGS)

# After a change to the dependencies in a pyproject.toml; LOCK_FLAGS=--upgrade
# moves every pin to the newest release allowed.
lock: $(STAMP_TEST)
	$(BIN)/python scripts/lock.py $(LOCK_FLAGS)

# The test environment alone, for scripts/container-test.
venv: $(STAMP_TEST)
	@:

container-test:
	scripts/container-test

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache .hypothesis
