# mrcps developer commands. `make demo` runs the main job, `make test` the whole suite.
# Both install from the lock files requirements-*.lock (exact versions and hashes, every
# transitive dependency too), so two fresh machines get the same environment; `make lock`
# refreshes them, `make test-latest` runs the suite on today's newest releases instead.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
LOCK_TEST := requirements-test.lock
LOCK_DEMO := requirements-demo.lock
# the lock is universal (every platform and Python >= 3.11, with markers); uv resolves it
UV_COMPILE = $(BIN)/uv pip compile --quiet --universal --python-version 3.11 --generate-hashes \
	--custom-compile-command 'make lock'

.PHONY: demo test lint typecheck pytest docs lock test-latest bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# the lock's packages, checked against their hashes, then mrcps itself, editable, built by the
# locked hatchling (no build isolation: nothing is fetched at today's version)
$(VENV)/.installed: $(LOCK_DEMO) pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --require-hashes --no-deps -r $(LOCK_DEMO)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

$(VENV)/.installed-test: $(LOCK_TEST) pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --require-hashes --no-deps -r $(LOCK_TEST)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m pip check
	touch $@ $(VENV)/.installed

demo: $(VENV)/.installed
	$(BIN)/mrcps sim clyde-demo --render clyde.gif --plot clyde-trajectories.png
	@echo "wrote clyde.gif (animation) and clyde-trajectories.png (trajectory plot)"

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/lint-imports

typecheck: $(VENV)/.installed-test
	$(BIN)/mypy

docs: $(VENV)/.installed-test
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet --site-dir site

pytest: $(VENV)/.installed-test
	$(BIN)/python -m pytest

test: lint typecheck docs pytest

# refresh both locks from pyproject.toml (and requirements-tools.in) at today's releases; the
# demo lock is held to the test lock's versions, so the two never disagree
lock: $(VENV)/.installed-test
	$(UV_COMPILE) pyproject.toml requirements-tools.in --all-extras -o $(LOCK_TEST) --upgrade
	$(UV_COMPILE) pyproject.toml requirements-tools.in --extra fast --extra render -c $(LOCK_TEST) -o $(LOCK_DEMO) --upgrade

# the suite against the newest releases (not the lock), in a venv of its own: drift shows here
# before a `make lock` takes it in. Not run by CI.
test-latest:
	rm -rf .venv-latest
	$(PYTHON) -m venv .venv-latest
	.venv-latest/bin/python -m pip install --quiet --upgrade pip
	.venv-latest/bin/python -m pip install --quiet --upgrade -e '.[test,bench]'
	.venv-latest/bin/python -m pip list --format=freeze > .venv-latest/versions.txt
	touch .venv-latest/.installed-test .venv-latest/.installed
	$(MAKE) lint typecheck docs pytest VENV=.venv-latest LOCK_TEST=.venv-latest/versions.txt
	@echo "test-latest: passed with the releases in .venv-latest/versions.txt"

bench: $(VENV)/.installed-test
	$(BIN)/mrcps bench

clean:
	rm -rf $(VENV) .venv-latest site .pytest_cache .mypy_cache .ruff_cache .import_linter_cache
