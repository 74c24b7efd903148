# The two commands a new user needs: `make demo` (the main job) and `make test` (the suite).
# Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: venv demo test bench clean

$(BIN)/swarm: pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[test,ray]"
	touch $(BIN)/swarm

venv: $(BIN)/swarm

demo: venv
	$(BIN)/swarm demo

test: venv
	$(BIN)/python -m pytest

bench: venv
	$(BIN)/swarm bench sim

clean:
	rm -rf $(VENV) runs .pytest_cache
