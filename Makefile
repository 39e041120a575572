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

# The robot pipeline on planar2, end to end (sample -> OMPL data -> train -> plan -> compare):
# a few minutes on 2 cores; results and figure in runs/demo-planar2/.
demo: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) experiments/robot_pipeline.py robots/planar2.toml --quick

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .
