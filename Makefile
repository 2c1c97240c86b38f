# Two commands for a fresh machine: `make lab` and `make test` (see README.md).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# CPU build of torch; on a laptop with plain PyPI add  TORCH_INDEX=https://download.pytorch.org/whl/cpu
TORCH := torch==2.13.0
TORCH_INDEX ?=
NBTIMEOUT ?= 900
export VTK_DEFAULT_OPENGL_WINDOW ?= vtkEGLRenderWindow

.PHONY: lab test lint format data student clean-venv

$(BIN)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH) $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $@

lab: $(BIN)/.installed
	$(BIN)/jupyter lab notebooks/

test: $(BIN)/.installed
	GRAINS_FAST=1 $(BIN)/python -m pytest tests notebooks --ignore=notebooks/student --nbmake --nbmake-timeout=$(NBTIMEOUT) -p no:cacheprovider

lint: $(BIN)/.installed
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

format: $(BIN)/.installed
	$(BIN)/ruff format . && $(BIN)/ruff check --fix .

student: $(BIN)/.installed
	$(BIN)/python tools/make_student_notebooks.py

data: $(BIN)/.installed
	$(BIN)/python scripts/make_data.py

clean-venv:
	rm -rf $(VENV)
