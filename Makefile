# One-command set-up, tests and demo. Everything the project needs is installed from here.
SHELL := /bin/bash
VENV  ?= .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test test-all demo verify bench clean

# Debian packages: LIGGGHTS (with ParaView's pvpython), MPI, and Chromium for the page's browser test.
setup: $(STAMP)
	@missing=""; \
	command -v liggghts >/dev/null || missing="$$missing liggghts"; \
	command -v mpirun >/dev/null || missing="$$missing openmpi-bin"; \
	command -v chromium >/dev/null || missing="$$missing chromium"; \
	if [ -n "$$missing" ]; then echo "installing$$missing with apt-get"; \
	  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing; fi

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	@touch $(STAMP)

# pytest exits 5 when it collected no test: that is a failure here, not a pass.
test: setup
	$(PY) -m pytest -m "not slow" -q; rc=$$?; [ $$rc -ne 5 ] || { echo "no tests collected"; exit 1; }; exit $$rc

test-all: setup
	$(PY) -m pytest -q

# The default campaign: all four scenes at demo size on 2 MPI ranks, then the report.
demo: setup
	$(VENV)/bin/dcw kernel dem_cases/materials/paper.toml dem_cases/materials/glass.toml
	$(VENV)/bin/dcw campaign dem_cases/campaigns/default.toml

# Every scene with three seeds at two sizes and two CG widths: the verdict table with its trends.
verify: setup
	$(VENV)/bin/dcw campaign dem_cases/campaigns/verify.toml

bench: setup
	$(PY) -m pip install -q -e '.[test,bench]'
	OPENBLAS_NUM_THREADS=1 $(PY) -m benchmarks.run

clean:
	rm -rf $(VENV) build *.egg-info
