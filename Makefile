# The two commands a newcomer needs: `make bench` (the main job) and `make test`.
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
export HF_HUB_OFFLINE = 1
export TOKENIZERS_PARALLELISM = false
# VENV=.venv-py312 PYTHON=python3.12 make test: the same on another Python.
export VENV ?= .venv
export PYTHON ?= python3.11

.PHONY: setup bench test test-all

setup:
	@bash scripts/setup.sh

bench: setup
	$(VENV)/bin/mt3 bench

test: setup
	$(VENV)/bin/python -m pytest -q

test-all: setup
	$(VENV)/bin/python -m pytest -q -m ""
