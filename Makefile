# modman: `make demo` runs the main job, `make test` the whole suite. Both create .venv when missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# numba kernels compiled and cached ahead of use, afresh whenever a file with kernels changes
# (numba would keep a caller's cached code when only its callee's file changed)
COMPILED := $(VENV)/.compiled
KERNEL_SOURCES := $(shell grep -rl --include='*.py' '@njit' src/modman 2>/dev/null)
SOURCES := src tests benchmarks examples

.PHONY: demo test check lint format typecheck bench compile system-deps clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

# without it the first `modman ik` compiles for tens of seconds; prints one line per step
$(COMPILED): $(STAMP) $(KERNEL_SOURCES)
	@$(BIN)/python -m modman.precompile --fresh && touch $(COMPILED) \
		|| echo "modman: a step failed (above): its kernels compile on first use; 'make compile' retries"

demo: $(COMPILED)
	$(BIN)/modman demo

test: $(COMPILED) system-deps check
	$(BIN)/python -m pytest

check: lint typecheck

lint: $(STAMP)
	$(BIN)/ruff check $(SOURCES)
	$(BIN)/ruff format --check $(SOURCES)

format: $(STAMP)
	$(BIN)/ruff format $(SOURCES)
	$(BIN)/ruff check --fix $(SOURCES)

typecheck: $(STAMP)
	$(BIN)/mypy

bench: $(COMPILED)
	$(BIN)/python benchmarks/run.py

# a clean build of the kernel cache, by hand
compile: $(STAMP)
	$(BIN)/python -m modman.precompile --fresh
	@touch $(COMPILED)

# Debian packages the browser test needs (chromium, chromium-driver); installed only when missing.
system-deps:
	@sh scripts/system-deps.sh

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis build src/*.egg-info
