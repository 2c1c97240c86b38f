# Two commands for a fresh machine: `make lab` and `make test` (see README.md).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# CPU build of torch; on a laptop with plain PyPI add  TORCH_INDEX=https://download.pytorch.org/whl/cpu
TORCH := torch==2.13.0
TORCH_INDEX ?=
NBTIMEOUT ?= 900
export VTK_DEFAULT_OPENGL_WINDOW ?= vtkEGLRenderWindow

.PHONY: lab lab-solutions test lint format data student assign grade clean-venv

$(BIN)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH) $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $@

# Students: their own copies (made once; existing copies, with their work, are kept).
lab: student
	$(BIN)/jupyter lab notebooks/student/

# Instructors: the teacher copies, solutions and hidden tests included.
lab-solutions: $(BIN)/.installed
	$(BIN)/jupyter lab notebooks/

test: $(BIN)/.installed
	GRAINS_FAST=1 $(BIN)/python -m pytest tests notebooks --ignore=notebooks/student --nbmake --nbmake-timeout=$(NBTIMEOUT) -p no:cacheprovider

lint: $(BIN)/.installed
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

format: $(BIN)/.installed
	$(BIN)/ruff format . && $(BIN)/ruff check --fix .

student: $(BIN)/.installed
	$(BIN)/python tools/course.py student

# The release for a class: dist/student/ (hand out) and dist/autograder/ (keep).
assign: $(BIN)/.installed
	$(BIN)/python tools/course.py assign --out dist

# Grade a folder of submitted notebooks: grades/gradebook.csv and grades/feedback/.
SUBMISSIONS ?= submissions
grade: $(BIN)/.installed
	$(BIN)/python tools/course.py grade $(SUBMISSIONS) --autograder dist/autograder --out grades

data: $(BIN)/.installed
	$(BIN)/python scripts/make_data.py

clean-venv:
	rm -rf $(VENV)
