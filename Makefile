# Two commands on a fresh clone: `make figures` (the main job) and `make test`.
# Each creates .venv and installs lipgym with its dev extra on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: figures test lint bench clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev]"
	touch $(STAMP)

figures: $(STAMP)
	MUJOCO_GL=egl $(PY) -m lipgym.figures --out docs/figures

test: $(STAMP)
	$(VENV)/bin/ruff check .
	MUJOCO_GL=egl $(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: $(STAMP)
	$(PY) benchmarks/bench_lip.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .ruff_cache
