# The two commands of the README's quickstart: `make run` and `make test` (what CI runs).
# Both create the virtual environment in .venv/ when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PIP := $(BIN)/python -m pip --quiet --disable-pip-version-check
# The paper's experiments, behaviors/paper/<name>.yaml -> docs/figures/<name>.{json,png}, and
# standing/multitask.yaml -> docs/figures/standing_multitask.{json,png}.
FIGURES := paper/elbow_oscillation paper/conflicting_posture paper/multitask standing/multitask

.PHONY: run test test-fast test-external lint bench figures core clean

# The compiled core's sources: editing them reinstalls, which rebuilds wbcspec/_core.
CORE_SOURCES := CMakeLists.txt tools/build_backend.py $(wildcard src/core/*.cpp src/core/*.hpp)

$(STAMP): pyproject.toml $(CORE_SOURCES)
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null || \
	  { echo "wbcspec needs Python 3.11 or newer: make PYTHON=python3.11 ..."; exit 1; }
	@test -x $(BIN)/python || { echo "creating $(VENV)/"; $(PYTHON) -m venv $(VENV); }
	@echo "installing wbcspec and its dependencies into $(VENV)/ (log: $(VENV)/install.log)"
	@# pip's and setuptools' notices go to the log; it is shown when the install fails.
	@{ $(PIP) install --upgrade pip && $(PIP) install -e '.[dev]'; } > $(VENV)/install.log 2>&1 \
	  || { cat $(VENV)/install.log; echo "installing into $(VENV)/ failed (log above)"; exit 1; }
	@touch $(STAMP)

run: $(STAMP)
	$(BIN)/wbc run behaviors/paper/elbow_oscillation.yaml

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pyright --pythonpath $(BIN)/python
	$(BIN)/python -m pytest

# The tests without the closed-loop simulations and the slowest others (`@pytest.mark.slow`).
test-fast: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -m "not slow"

# The public models that `make test` skips (the `external` extra, about 500 MB): dm_control's
# CMU humanoid and example-robot-data's URDFs, run in tests/test_external_models.py and checked
# against Pinocchio's own URDF parser in tests/test_robot.py.
test-external: $(STAMP)
	$(PIP) install -e '.[dev,external]'
	$(BIN)/python -m pytest tests/test_external_models.py tests/test_robot.py -rs

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/pyright --pythonpath $(BIN)/python

# Reruns the experiments under all four controllers, then rewrites the README's table from the
# JSON files (tests/test_paper_table.py fails when the README and the JSON disagree). A run that
# diverges exits 1 but writes its JSON: the table says where it diverged.
figures: $(STAMP)
	@for file in $(FIGURES); do \
	  name=$$(echo $$file | sed 's|^paper/||; s|/|_|'); \
	  echo "$(BIN)/wbc compare controllers behaviors/$$file.yaml"; \
	  rm -f docs/figures/$$name.json; \
	  $(BIN)/wbc compare controllers behaviors/$$file.yaml --no-record --quiet \
	    --overwrite --json docs/figures/$$name.json --plot docs/figures/$$name.png \
	    || test -s docs/figures/$$name.json || exit 1; \
	done
	$(BIN)/python -m wbcspec.paper_table docs/figures --readme README.md

# The compiled core built in place (wbcspec/_core) without reinstalling, for a checkout run with
# another environment's Python: `make core PYTHON_BIN=/path/to/venv/bin/python` (it needs the
# build requirements of pyproject.toml, which it installs there first).
PYTHON_BIN ?= $(abspath $(BIN)/python)
core:
	$(PYTHON_BIN) -m pip install --quiet --disable-pip-version-check 'nanobind>=2.9' \
	  'cmeel-eigen>=3.4' 'libpinocchio>=4.1,<5'
	cmake -S . -B build/inplace -G Ninja -DPython_EXECUTABLE=$(PYTHON_BIN) > /dev/null
	cmake --build build/inplace

bench: $(STAMP)
	$(BIN)/wbc bench
	$(BIN)/wbc bench --base floating

clean:
	rm -rf $(VENV) runs build .pytest_cache .ruff_cache wbcspec/_core.*.so
