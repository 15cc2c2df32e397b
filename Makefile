# `make test` and `make run` create .venv with the standard library's venv when it is missing,
# install the project with its test and sweep extras into it (the sweep's: Ray and pyarrow, for
# `spinoza sweep`), compile the numba kernels once (so that the first `make run` answers in seconds,
# not minutes), then run.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# `make run PORT=8001` when 8000 is taken
PORT ?= 8000

.PHONY: test test-slow run lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# setuptools warns on every editable install that a folder named like the package may shadow it
# (ours is the package): silenced, as the only thing pip would print.
QUIET_PIP := PYTHONWARNINGS="ignore:Editable installation:UserWarning"

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet --upgrade pip
	$(QUIET_PIP) $(BIN)/pip install --quiet -e '.[test,sweep]'
	$(BIN)/python -m server.warmup
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/lint-imports

test: lint
	$(BIN)/pytest

test-slow: $(STAMP)
	$(BIN)/pytest -m slow

run: $(STAMP)
	$(BIN)/spinoza serve --scenario lab --port $(PORT)

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
