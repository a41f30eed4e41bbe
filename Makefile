VENV ?= .venv
PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.simuser-setup

.PHONY: setup test run bench lint docs clean

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/setup.sh tests/frontend/browser/package-lock.json
	VENV=$(VENV) bash scripts/setup.sh
	touch $@

lint: setup
	$(PYTHON) -m ruff check .
	$(PYTHON) -m ruff format --check .
	$(PYTHON) -m mypy sim core backend worker simuser frontend
	$(VENV)/bin/lint-imports

# The documentation, into the git-ignored build/site; --strict fails on a broken link or a page left out.
docs: setup
	$(PYTHON) -m mkdocs build --strict --quiet

test: lint docs
	$(PYTHON) -m pytest

run: setup
	VENV=$(VENV) bash scripts/run.sh

bench: setup
	$(VENV)/bin/simuser bench

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .import_linter_cache build/site
