# The two commands a new user needs: `make demo` (the main job) and `make test` (the suite).
# Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: venv demo test bench clean

# torch is pinned to its CPU build, torch==2.13.0+cpu (constraints.txt). PyPI carries only the CUDA build of torch
# 2.13.0 for Linux (multi-GB with its nvidia-* packages and triton); the CPU build is on PyTorch's own wheel index.
# TORCH_INDEX: a package index that serves torch==2.13.0+cpu, used when set. Unset: pip's own configuration first
# (a local wheel house or a mirror that has the CPU build), then PyTorch's CPU index, saying so.
# torch goes in first and alone, so a failure there is about torch and nothing else.
TORCH_INDEX ?=
TORCH_CPU_INDEX := https://download.pytorch.org/whl/cpu
PIP := $(BIN)/python -m pip install -q -c constraints.txt

$(BIN)/swarm: pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	@if [ -n "$(TORCH_INDEX)" ]; then \
	  echo "$(PIP) torch --extra-index-url $(TORCH_INDEX)"; $(PIP) torch --extra-index-url "$(TORCH_INDEX)"; \
	else \
	  echo "$(PIP) torch"; \
	  $(PIP) torch 2>$(VENV)/torch-install.log || { \
	    echo "make: pip's configured indexes have no torch==2.13.0+cpu; trying PyTorch's CPU index $(TORCH_CPU_INDEX)"; \
	    $(PIP) torch --extra-index-url "$(TORCH_CPU_INDEX)" || { cat $(VENV)/torch-install.log >&2; \
	      echo "make: no CPU build of torch found; set TORCH_INDEX to an index that has torch==2.13.0+cpu" >&2; exit 1; }; }; \
	fi
	$(PIP) -e ".[test,ray]"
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
