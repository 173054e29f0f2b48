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

# Main job (under 10 min on 2 cores): train a short residual PPO run on the engine (acceleration level on the best
# tuned controller, nlimc, with the Optuna-searched hyperparameters and residual scale), then score it, the best
# shipped agent (best on the validation seeds), its prior and the best of the book's own laws (fo-st-pid-smc) on 20
# paired evaluation seeds -> runs/main/eval/summary.md (results/agents*.md: the 5-seed, 100-seed studies).
MAIN_PRIOR := nlimc
MAIN_SHIPPED := results/agents/ars-acc-ff30-fade
MAIN_HP := agents/hyperparams/ppo-engine-searched.yaml
MAIN_SCALE := 0.599
run: $(STAMP)
	$(BIN)/python train.py train --algo ppo --prior $(MAIN_PRIOR) --prior-json '{"gains": "tuned"}' \
		--level acceleration --residual-scale $(MAIN_SCALE) --hyperparams-file $(MAIN_HP) \
		--timesteps 1000000 --eval-seeds 0 --out runs/main/ppo-$(MAIN_PRIOR)
	$(BIN)/python train.py eval --policies agent=runs/main/ppo-$(MAIN_PRIOR) shipped=$(MAIN_SHIPPED) \
		$(MAIN_PRIOR)@tuned fo-st-pid-smc@tuned --reference $(MAIN_PRIOR)@tuned --seeds 20 --out runs/main/eval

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
