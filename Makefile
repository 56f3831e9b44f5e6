# Two set-up commands on a fresh clone with only python3: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test docs lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev,solvers,dask,viz,docs]"
	$(PY) -m quadplan._aot  # the plan path's kernels compiled ahead of time (~30 s CPU once; numba's JIT if it fails)
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/quadplan maps check maps/*.txt maps/*.json
	$(VENV)/bin/quadplan demo --out out/demo

test: $(STAMP)
	$(VENV)/bin/ruff check quadplan tests benchmarks
	$(PY) -m pytest -q -n 2 tests

docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir out/site

bench: $(STAMP)
	$(PY) benchmarks/collision.py

clean:
	rm -rf $(VENV) out
