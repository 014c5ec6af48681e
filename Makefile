# One command each: `make run` (the live server) and `make test` (the whole suite).
# Both create .venv and install the project into it when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench lint clean browser

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,dev]'
	touch $(STAMP)

# Inside the repository, runs and saved scenarios stay in ./data (ignored by git).
run: $(STAMP)
	$(BIN)/quadavoid serve --data data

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
	$(BIN)/ruff check quadavoid_app tests benchmarks examples
	$(BIN)/mypy quadavoid_app
	$(BIN)/lint-imports

clean:
	rm -rf $(VENV) .pytest_cache
