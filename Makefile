# The two set-up commands of the README: `make demo` and `make test`.
# Each creates .venv when missing, installs torch==2.13.0 first (the CPU build), then the
# package with its dev and cluster (Ray) extras, and Debian's chromium for the browser test of
# the meshcat replay (skipped, with a message, where apt-get cannot install it), then runs.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test lint install

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev,cluster]'
	command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium) \
		|| echo "chromium could not be installed (needs apt-get as root): the browser test will skip"
	touch $(STAMP)

# The robot pipeline on planar2, end to end (sample -> OMPL data -> train -> plan -> compare):
# a few minutes on 2 cores; results and figure in runs/demo-planar2/.
demo: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) experiments/robot_pipeline.py robots/planar2.toml --quick

# Two pytest workers (pytest-xdist): the suite is CPU-bound and CI has 2 cores.
test: $(STAMP)
	$(PY) -m pytest -q -n 2

lint: $(STAMP)
	$(VENV)/bin/ruff check .
