# rldt-course: every target creates .venv from environment.txt on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: reproduce test test-exercises lab bench exercises autograder clean

$(STAMP): environment.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r environment.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

## The main job: the paper's experiments in quick mode, figures and a report in results/.
reproduce: $(STAMP)
	$(BIN)/python -m rldt_course reproduce --quick --out results

## The test suite graders and CI run (reference package and solutions), on two workers (pytest-xdist):
## the tests are independent, and the CI machine has two cores.
test: $(STAMP)
	$(BIN)/python -m pytest -n 2

## Grade the student's copy in exercises/.
test-exercises: $(STAMP)
	$(BIN)/python -m pytest --impl=exercises

## Jupyter on the course notebooks.
lab: $(STAMP)
	$(BIN)/jupyter lab notebooks/

## Speed benchmarks (medians are printed).
bench: $(STAMP)
	$(BIN)/python -m benchmarks

## Regenerate exercises/ from solutions/.
exercises: $(STAMP)
	$(BIN)/python -m rldt_course.grading generate

## The Gradescope autograder zip, dist/autograder.zip (no solutions/); HIDDEN=DIR adds an instructor's hidden tests.
autograder: $(STAMP)
	$(BIN)/python -m rldt_course.grading.autograder build --out dist/autograder.zip $(if $(HIDDEN),--hidden-tests $(HIDDEN))

clean:
	rm -rf $(VENV) results dist .pytest_cache

## As users install it (issue 14): the wheel in a fresh venv outside the checkout, and every
## dependency at its floor (both also run in CI; each prints its timings).
.PHONY: wheel-check floors
wheel-check:
	bash .ci/wheel_check $(PYTHON)

floors:
	bash .ci/lowest_versions $(PYTHON)
