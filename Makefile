# The two commands: `make demo` and `make test`. Both bootstrap everything they need.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
NODE_DIR := tests/telemetry/mcap_check
NODE_STAMP := $(NODE_DIR)/node_modules/.installed
DEMO ?= scenarios/paper_fig7.toml

.PHONY: demo test lint typecheck format bench install clean lock golden

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# constraints.txt pins every package, so two machines get the same versions (and the golden
# digests of tests/test_golden.py hold). Regenerate it with `make lock` after changing pyproject.
$(STAMP): pyproject.toml constraints.txt | $(PY)
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev,dask]'
	touch $(STAMP)

install: $(STAMP)

# Foxglove's own TypeScript MCAP reader, used by the tests to prove a log opens in Foxglove.
$(NODE_STAMP): $(NODE_DIR)/package.json
	cd $(NODE_DIR) && npm install --no-audit --no-fund --loglevel=error
	touch $(NODE_STAMP)

demo: $(STAMP)
	$(VENV)/bin/sna run $(DEMO)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

test: $(STAMP) $(NODE_STAMP) lint typecheck
	$(PY) -m pytest -n 2 -q

typecheck: $(STAMP)
	$(VENV)/bin/mypy

bench: $(STAMP)
	@for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

lock: $(STAMP)
	echo '# Every package pinned (pip install -c constraints.txt): `make lock` writes it from the venv.' > constraints.txt
	$(PY) -m pip freeze --exclude-editable | grep -iv '^sna[ =]' >> constraints.txt

# Re-record the golden digests of the shipped scenarios (a change of behaviour: commit them alone,
# saying why).
golden: $(STAMP)
	$(PY) tests/test_golden.py --update

clean:
	rm -rf $(VENV) $(NODE_DIR)/node_modules .pytest_cache .ruff_cache .hypothesis
