# Only Python 3.11 and make are needed on the machine: everything else installs into .venv.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.tifish-installed
LOCK := requirements.lock
DEMO := demos/out

.PHONY: demo demo-real test test-slow lock lower-bounds clean

# The exact versions CI and `make` use come from the lock file (pip-compile's output, installed
# with plain pip, so this machine's pip configuration and indexes apply); pyproject.toml holds
# the ranges a user's own environment may satisfy. --no-deps: nothing outside the lock is
# installed, and `pip check` fails if the lock misses a dependency.
$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --no-deps -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps -e .
	$(BIN)/python -m pip check
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python demos/run_demo.py $(DEMO)

demo-real: $(STAMP)
	$(BIN)/python demos/real/run.py $(DEMO)/real

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

# Re-solve the lock after changing pyproject.toml's ranges; pins that still fit are kept
# (pip-compile --upgrade moves them all to the newest allowed). pip-tools lives in its own venv.
lock:
	$(PYTHON) -m venv $(VENV)-lock
	$(VENV)-lock/bin/python -m pip install --quiet pip-tools
	$(VENV)-lock/bin/pip-compile --quiet --extra test --strip-extras --no-emit-index-url \
		--no-emit-find-links -o $(LOCK) pyproject.toml

# pip install . into a fresh venv that already holds numpy, scipy, h5py and pandas at the lower
# bounds pyproject.toml declares, then the quick tests that use them.
lower-bounds:
	PYTHON=$(PYTHON) bash .ci/lower-bounds

clean:
	rm -rf $(VENV) $(VENV)-lock $(DEMO)
