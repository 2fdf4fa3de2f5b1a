# `make run`: one real training run (QMIX, 15-piston Pistonball, 100k steps) into results/.
# `make test`: the fast tier (unit, maths, config, adapters, short end-to-end runs; tests marked
# `slow` left out), as two pytest processes side by side (tests/parallel_tier.py). `make test-all`: every test (learning runs, Slurm, Ray, PostgreSQL included).
# All create .venv and install the project on first use.
VENV ?= .venv
PY := $(VENV)/bin/python
ALG ?= qmix
ENV ?= pistonball
ARGS ?=

.PHONY: install run test test-all bench

$(VENV)/.installed: setup.py
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0 'setuptools<82'
	$(PY) -m pip install -q -e '.[test]'
	touch $@

install: $(VENV)/.installed

run: install
	$(PY) src/main.py --config=$(ALG) --env-config=$(ENV) $(if $(ARGS),with $(ARGS),)

test: install
	$(PY) tests/parallel_tier.py -n 2 -m "not slow"

test-all: install
	$(PY) -m pytest tests --durations=25

bench: install
	$(PY) bench/pistonball_env.py
	$(PY) bench/qmix_training.py
