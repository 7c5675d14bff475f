# Two commands do everything on a fresh clone:  `make demo`  and  `make test`.
SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c
VENV ?= .venv
# pip here warns about every absent local index folder; keep real messages only
QUIET := 2>&1 | { grep -v 'is ignored: it is neither a file nor a directory' || true; }
PY := $(VENV)/bin/python
# what runs from the venv keeps its bytecode in one cache inside it (made on first import; the
# install compiles nothing): with PYTHONDONTWRITEBYTECODE set, as on this machine, every
# process compiled numpy, scipy and the package again at each import (0.8 -> 1.6 s a
# subprocess; the suite 321 -> 396 s)
RUN := env -u PYTHONDONTWRITEBYTECODE PYTHONPYCACHEPREFIX=$(abspath $(VENV))/pycache $(PY)
STAMP := $(VENV)/.installed

# pytest workers of `make test` (pytest-xdist): one per CPU; each test file stays whole in one
# worker (--dist loadfile), so its module fixtures are computed once; the ten slowest are listed
TEST_JOBS ?= auto

GLP_VENV ?= .venv-glp
GLP_STAMP := $(GLP_VENV)/.installed

.PHONY: venv demo test bench bench-glp clean

venv: $(STAMP)

$(STAMP): requirements.txt setup.py
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --no-compile -r requirements.txt $(QUIET)
	$(PY) -m pip install -q --no-deps -e . $(QUIET)
	touch $(STAMP)

demo: $(STAMP)
	$(RUN) -m gnss_ins_fusion.apps.demo

test: $(STAMP)
	$(RUN) -m pytest -q -n $(TEST_JOBS) --dist loadfile --durations=10

bench: $(STAMP)
	$(RUN) bench/run_all.py

# the phone SPP against gnss-lib-py (its own environment: pandas, plotly, georinex...)
$(GLP_STAMP): bench/gnss_lib_py/requirements.txt
	test -x $(GLP_VENV)/bin/python || python3 -m venv $(GLP_VENV)
	$(GLP_VENV)/bin/python -m pip install -q -r bench/gnss_lib_py/requirements.txt $(QUIET)
	touch $(GLP_STAMP)

bench-glp: $(STAMP) $(GLP_STAMP)
	$(PY) bench/spp_gsdc.py --glp-python $(GLP_VENV)/bin/python

clean:
	rm -rf $(VENV) $(GLP_VENV) build *.egg-info
