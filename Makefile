# The two commands a newcomer needs: `make bench` (the main job) and `make test`.
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
export HF_HUB_OFFLINE = 1
export TOKENIZERS_PARALLELISM = false

.PHONY: setup bench test test-all

setup:
	@bash scripts/setup.sh

bench: setup
	.venv/bin/mt3 bench

test: setup
	.venv/bin/python -m pytest -q

test-all: setup
	.venv/bin/python -m pytest -q -m ""
