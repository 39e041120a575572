# The two set-up commands of the README: `make demo` and `make test`.
# Each creates .venv when missing, installs torch==2.13.0 first (the CPU build), then the
# package with its dev and cluster (Ray) extras, mplib in an environment of its own (.venv-mplib:
# mplib 0.2.1 needs numpy < 2, pinocchio numpy >= 2; the external baseline row,
# cspace_geodesic/evaluation/mplib_baseline.py), and Debian's chromium for the browser test of
# the meshcat replay (skipped, with a message, where apt-get cannot install it), then runs.
VENV ?= .venv
MPLIB_VENV ?= .venv-mplib
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test lint install

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev,cluster]'
	test -x $(MPLIB_VENV)/bin/python || python3 -m venv $(MPLIB_VENV)
	$(MPLIB_VENV)/bin/python -m pip install --quiet mplib \
		|| echo "mplib could not be installed: its baseline row and test will skip"
	command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium) \
		|| echo "chromium could not be installed (needs apt-get as root): the browser test will skip"
	touch $(STAMP)

# The robot pipeline on planar2, end to end (sample -> OMPL data -> train -> plan -> compare):
# a few minutes on 2 cores; results and figure in runs/demo-planar2/.
demo: $(STAMP)
	OMP_NUM_THREADS=1 $(VENV)/bin/cspace-geodesic study experiments/robots/pipeline_planar2_quick.toml --workers 2

# Two pytest workers (pytest-xdist): the suite is CPU-bound and CI has 2 cores; -rs lists
# every skip with its reason. Then the tests marked `reproduction` (they train a field and
# compare it with a measured number; tests/conftest.py) once more with torch held to another
# CPU capability than the one it runs (avx2 where it runs AVX512, default where AVX2; none
# below DEFAULT), so a result that holds on one instruction set only fails here (issue 39;
# tests/conftest.py refuses a capability torch does not take). Then the README's
# headline tables: fails while a result one quotes is not current for the code and its table
# does not say so (cspace-geodesic results check --headline, a few seconds; --stamp writes the
# stale notice, cspace-geodesic results rerun re-runs them, --headline --fresh is the check of
# a round's final code; docs/reproducibility.md).
test: $(STAMP)
	$(PY) -m pytest -q -n 2 -rs --durations=25
	set -e; \
	other=$$($(PY) -c "import torch; print({'AVX512': 'avx2', 'AVX2': 'default'}.get(torch.backends.cpu.get_cpu_capability(), ''))"); \
	if [ -z "$$other" ]; then \
		echo "torch runs its DEFAULT kernels here: no other CPU capability to hold it to; second pass skipped"; \
	else \
		echo "reproduction tests again under ATEN_CPU_CAPABILITY=$$other"; \
		ATEN_CPU_CAPABILITY=$$other $(PY) -m pytest -q -n 2 -rs -m reproduction; \
	fi
	$(VENV)/bin/cspace-geodesic results check --headline

lint: $(STAMP)
	$(VENV)/bin/ruff check .
