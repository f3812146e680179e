# Everything a fresh clone needs: `make test` and `make demo` build the environment first.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip --quiet --disable-pip-version-check
STAMP  := $(VENV)/.installed

.PHONY: venv lint test demo bench colcon clean

venv: $(STAMP)

# Re-runs only when the requirements or the package metadata change.
$(STAMP): requirements.txt setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	$(PIP) install torch==2.13.0
	$(PIP) install -r requirements.txt
	$(PIP) install --no-deps -e .
	@# pyrvo (C++ RVO2) is the reference the engine is checked and benchmarked against; its tests
	@# skip cleanly where it cannot be installed.
	-$(PIP) install pyrvo==0.4.3
	@touch $(STAMP)

# ruff (ruff.toml) over the whole repository; mypy (mypy.ini) over the core packages. Both run, so that
# one report does not hide the other; lint fails if either finds something.
lint: venv
	@status=0; \
	echo "$(VENV)/bin/ruff check ."; $(VENV)/bin/ruff check . || status=1; \
	echo "$(VENV)/bin/mypy --config-file mypy.ini"; $(VENV)/bin/mypy --config-file mypy.ini || status=1; \
	exit $$status

test: venv lint
	$(PY) -m pytest -q test

demo: venv
	$(VENV)/bin/causal-predict demo

bench: venv
	$(PY) bench/bench_labels.py

# Build the package as a ROS 2 workspace would (colcon from PyPI), into build/ and install/.
colcon: venv
	. $(VENV)/bin/activate && colcon --log-base log build --base-paths . --build-base build --install-base install

clean:
	rm -rf $(VENV) build install log *.egg-info
