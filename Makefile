# Two commands on a fresh machine: `make train` and `make test`. Both create .venv if needed.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.ampkit-installed

.PHONY: setup train test test-all lint clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@# torch first, pinned to the CPU build on this disk, so nothing pulls a multi-GB CUDA build.
	@$(BIN)/python -c "import torch, sys; sys.exit(torch.__version__.split('+')[0] != '2.13.0')" 2>/dev/null \
		|| $(BIN)/pip install --disable-pip-version-check -q "torch==2.13.0"
	$(BIN)/pip install --disable-pip-version-check -q -e ".[dev]"
	@# motion_imitation's Laikago clips (dog_trot, ...): its source archive, read in place (no C++ build, no copy
	@# in the repo). Optional: without the registry the install goes on and ampkit reports the clips missing.
	@test -n "$$AMPKIT_MOTION_IMITATION" || test -s $(VENV)/share/ampkit/motion_imitation-0.0.6.tar.gz \
		|| $(BIN)/pip download --disable-pip-version-check -q --no-deps --no-binary :all: -d $(VENV)/share/ampkit \
			"motion-imitation==0.0.6" || echo "warning: motion-imitation==0.0.6 not downloaded; its dog clips are missing"
	@touch $(STAMP)

setup: $(STAMP)

train: $(STAMP)
	$(BIN)/ampkit train

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy

# one pytest worker per core (pytest-xdist); each test file stays on one worker, so its fixtures are built once
XDIST ?= -n auto --dist loadfile

test: lint
	$(BIN)/pytest -m "not slow" $(XDIST) $(PYTEST_ARGS)

test-all: lint
	$(BIN)/pytest $(XDIST) $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
