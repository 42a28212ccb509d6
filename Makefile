# Quick start:   make demo   (set up; the shipped models vs every baseline; then train REQIBA, evaluate, plot)
#                make test   (set up, run the test suite)
#                make docs   (set up, build the documentation site into site/, warnings as errors)
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test test-slow demo demo-models lint bench docs docs-serve

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# CPU build of torch first (a plain `torch` requirement would pull a multi-GB CUDA build)
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e ".[dev,zoo,ray,docs,fleet]"
	# the commit-message rule (subject <= 72 characters) for commits made in this checkout
	-git config core.hooksPath .githooks 2>/dev/null
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q --runslow

demo: $(STAMP)
	$(BIN)/reqiba demo

# Regenerate the models `reqiba demo` ships (reqiba_sb3/data/: fast preset, seed 0; a few minutes per model).
demo-models: $(STAMP)
	$(BIN)/python -m reqiba_sb3.cli.demo_models

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python bench/env_speed.py

# The site of docs/ (mkdocs.yml): strict, so a broken link or anchor, a page missing from the nav or a
# docstring mkdocstrings cannot render fails the build. NO_MKDOCS_2_WARNING hides Material's banner.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --clean

docs-serve: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs serve
