# posture-mj: the two quick-start commands are `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip "setuptools>=69" wheel
	$(PY) -m pip install --quiet -e ".[test,distributed]"
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/posture-mj demo --out out

test: $(STAMP)
	@mkdir -p .pytest-run
	cd .pytest-run && ../$(PY) -m pytest ../tests -q -p no:cacheprovider $(PYTEST_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(VENV)/bin/posture-mj bench --json out/bench.json

clean:
	rm -rf $(VENV) out .pytest-run build *.egg-info
