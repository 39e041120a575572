# The two set-up commands of the README: `make demo` and `make test`.
# Each creates .venv when missing, installs torch==2.13.0 first (the CPU build), then the
# package with its dev and cluster (Ray) extras, then runs.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test lint install

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev,cluster]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/cspace-geodesic train non_convex --goal -0.5,0.5 --data 10 --seed 0 --out runs/demo

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .
