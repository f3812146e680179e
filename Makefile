# Everything a fresh clone needs. `make test` and `make demo` build the environment first.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: venv test demo bench clean lint

venv: $(STAMP)

$(STAMP): setup.py setup.cfg requirements.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	-$(PY) -m pip install --quiet pyrvo==0.4.3
	@touch $(STAMP)

test: venv
	$(PY) -m pytest -q test

demo: venv
	$(VENV)/bin/causal-predict demo

bench: venv
	$(PY) bench/bench_labels.py

clean:
	rm -rf $(VENV) build install log *.egg-info
