# One command each: `make run` (the live server) and `make test` (the whole suite).
# Both create .venv and install the project into it when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

DOCS_STAMP := $(VENV)/.installed-docs
# setuptools says, on every editable install, that a folder named like the package may shadow
# it: true of any editable install and nothing to act on, so the install stays quiet
INSTALL := PYTHONWARNINGS='ignore:Editable installation' $(BIN)/pip install --quiet

.PHONY: run test bench lint docs docs-check clean browser

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(INSTALL) -e '.[test,dev]'
	touch $(STAMP)

# The documentation's tools (MkDocs Material, mkdocstrings): the [docs] extras.
$(DOCS_STAMP): pyproject.toml $(STAMP)
	$(INSTALL) -e '.[docs]'
	touch $(DOCS_STAMP)

# Inside the repository, runs and saved scenarios stay in ./data (ignored by git).
# `make run PORT=9000 VISER_PORT=9080` picks the ports of the API and of the 3D viewer,
# `DATA=folder` the data folder.
PORT ?= 8000
VISER_PORT ?= 8080
DATA ?= data
run: $(STAMP)
	$(BIN)/quadavoid serve --data $(DATA) --port $(PORT) --viser-port $(VISER_PORT)

# The browser tests drive Debian's Chromium; install it when we can (root with apt-get).
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Debian's chromium for the browser tests"; \
	    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; \
	  else \
	    echo "note: no chromium: the browser tests will be skipped (sudo apt-get install chromium)"; \
	  fi; }

test: $(STAMP) browser
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_realtime.py
	$(BIN)/python benchmarks/bench_fleet.py

lint: $(STAMP)
	$(BIN)/ruff check quadavoid_app tests benchmarks examples docs
	$(BIN)/mypy quadavoid_app
	$(BIN)/lint-imports

# The documentation site: built from docs/ and served at http://127.0.0.1:8001 (it works offline).
docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs serve --dev-addr 127.0.0.1:8001

# A broken link, a missing page or a bad docstring fails the build (CI runs this).
docs-check: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir .venv/site

clean:
	rm -rf $(VENV) .pytest_cache site
