# SimKnoT: `make test` sets everything up from a clean clone and runs the whole suite.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: install browser test demo lint typecheck pytest bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# torch==2.13.0 (pinned in pyproject.toml) installs from the local CPU wheel.
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

## browser: Debian's Chromium for the dashboard's browser tests (Playwright drives it; its own
## browser download does not work here). Installed once, as root, when it is missing.
CHROMIUM ?= /usr/bin/chromium
browser:
	@test -x $(CHROMIUM) || { \
	  echo "installing Debian's chromium for the browser tests"; \
	  { apt-get install -y -q chromium >/dev/null 2>&1 || \
	    { apt-get update -q >/dev/null && apt-get install -y -q chromium >/dev/null; }; } ; }
	@test -x $(CHROMIUM) || { echo "$(CHROMIUM) is missing: apt-get install chromium"; exit 2; }

## test: ruff, mypy and pytest (the code-quality checks are tests too: tests/test_code_quality.py)
test: $(STAMP) browser
	$(BIN)/python -m pytest -n 2 --durations=15 $(PYTEST_ARGS)

## demo: simknot serve on a temporary data dir, submit examples/lifelong-smoke.yaml, show the result
demo: $(STAMP)
	$(BIN)/python examples/demo.py

lint: $(STAMP)
	$(BIN)/ruff check .

typecheck: $(STAMP)
	$(BIN)/mypy

## bench: the SAC speed/quality benchmark against Stable-Baselines3 (JSON on stdout)
bench: $(STAMP)
	$(BIN)/python bench/sac.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
