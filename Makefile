# Two commands on a fresh clone: `make evaluate` (the main job) and `make test`.
# Each creates .venv and installs lipgym with its dev extra on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: evaluate train figures test lint bench clean
NPROC := $(shell nproc 2>/dev/null || echo 2)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev]"
	touch $(STAMP)

evaluate: $(STAMP)
	MUJOCO_GL=egl $(PY) evaluate.py --suite flat --episodes 10 --workers $(NPROC) \
		--json results/eval.json --csv results/eval.csv --plot results

train: $(STAMP)
	$(PY) train.py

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
