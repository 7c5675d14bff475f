# Two commands do everything on a fresh clone:  `make demo`  and  `make test`.
SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c
VENV ?= .venv
# pip here warns about every absent local index folder; keep real messages only
QUIET := 2>&1 | { grep -v 'is ignored: it is neither a file nor a directory' || true; }
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv demo test bench clean

venv: $(STAMP)

$(STAMP): requirements.txt setup.py
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q -r requirements.txt $(QUIET)
	$(PY) -m pip install -q --no-deps -e . $(QUIET)
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m gnss_ins_fusion.demo

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) build *.egg-info
