# The two commands of the README's quickstart: `make run` and `make test`.
# Both create the virtual environment in .venv/ when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint bench figures clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/wbc run behaviors/paper/elbow_oscillation.yaml

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

figures: $(STAMP)
	mkdir -p docs/figures
	for name in elbow_oscillation conflicting_posture multitask; do \
	  $(BIN)/wbc compare controllers behaviors/paper/$$name.yaml --no-record --quiet \
	    --json docs/figures/$$name.json --plot docs/figures/$$name.png || exit 1; \
	done

bench: $(STAMP)
	$(BIN)/wbc bench
	$(BIN)/wbc bench --base floating

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
