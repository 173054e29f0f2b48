# QuavWind: `make run` (main job) and `make test` (the test suite) work on a fresh machine.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv run test lint type bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# CPU torch first and pinned: a bare `torch` requirement would pull a multi-GB CUDA build.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[train,dev]"
	touch $(STAMP)

venv: $(STAMP)

# Main job: score SMC baselines on the default task over paired evaluation seeds; tables, logs and figures
# in runs/main/ (summary.md first).
run: $(STAMP)
	$(BIN)/python train.py eval --policies st-smc fo-st-pid-smc agnsmc ab-abftsmc st-pid-ismc --seeds 5 \
		--reference st-pid-ismc --out runs/main
	$(BIN)/python train.py report runs/main

lint: $(STAMP)
	$(BIN)/ruff check quav_gym baselines agents tests scripts train.py

test: lint
	$(BIN)/python -m pytest -q -m "not slow"

type: $(STAMP)
	$(BIN)/mypy quav_gym baselines agents

bench: $(STAMP)
	$(BIN)/python -m quav_gym.bench

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache .mypy_cache
