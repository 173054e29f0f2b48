# QuavWind: `make run` (main job) and `make test` (the test suite) work on a fresh machine.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv run test lint type bench clean clean-numba

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# CPU torch first and pinned: a bare `torch` requirement would pull a multi-GB CUDA build.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[train,dev,distributed]"
	touch $(STAMP)

venv: $(STAMP)

# Main job: train a residual SAC agent on the ST-SMC prior (small budget, a few minutes here) and score it against
# its prior and the baselines on paired evaluation seeds -> runs/train/sac-st-smc-seed0/summary.md
run: $(STAMP)
	$(BIN)/python train.py train --algo sac --prior st-smc --timesteps 20000

lint: $(STAMP)
	$(BIN)/ruff check quav_gym baselines agents tests scripts train.py

type: $(STAMP)
	$(BIN)/mypy quav_gym baselines agents

test: lint type
	$(BIN)/python -m pytest -q -m "not slow" --durations=15

bench: $(STAMP)
	$(BIN)/python train.py bench --training

# numba caches compiled kernels per module (*.nbi/*.nbc) and does not notice a change in a kernel they call from
# another module: `make clean-numba` after editing a compiled function if results look stale.
clean-numba:
	find quav_gym baselines -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-numba
	rm -rf $(VENV) runs .pytest_cache .ruff_cache .mypy_cache
