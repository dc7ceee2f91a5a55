# lookout: one entry point for a fresh machine. Rust tests run in the release profile so
# they reuse the release build instead of compiling every dependency a second time.
#   make demo   sets everything up and runs the main job
#   make test   sets everything up and runs every test
CARGO ?= cargo
PYTHON ?= python3
OUT ?= out
VENV := .venv
PY := $(VENV)/bin/python
WORKER := target/release/lookout-worker
STAMP := $(VENV)/.installed
# zenohd for the network namespace tests (tests/netns), built once: about 10 minutes.
ZENOHD := .tools/bin/zenohd

.PHONY: all build venv zenohd demo test test-rust test-python bench clean

all: build venv

build:
	$(CARGO) build --release --workspace --locked

# The Python learner in a virtual environment, reinstalled when its dependencies change.
venv: $(STAMP)
$(STAMP): learner/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e 'learner[report,export,test]'
	touch $(STAMP)

zenohd: $(ZENOHD)
$(ZENOHD):
	$(CARGO) install zenohd --version =1.10.2 --locked --root .tools

demo: build venv
	@mkdir -p $(OUT)
	@echo ">> [demo] baselines on 10 seeded games, default profile (thesis)"
	$(WORKER) baselines --env position_base --episodes 10 --seed 0 --png $(OUT)/demo.png
	@echo ">> [demo] the same games, reference profile (the author's code)"
	$(WORKER) baselines --env position_base --episodes 10 --seed 0 --profile reference
	@echo ">> [demo] simulation speed"
	$(WORKER) bench --env pattern_base --envs 64 --seconds 3
	$(WORKER) bench --env pattern_base_maps --envs 64 --seconds 3

test: build venv test-rust test-python

test-rust:
	$(CARGO) test --workspace --release --locked

test-python: build venv zenohd
	$(PY) -m pytest learner/tests tests -q

# The sweep of docs/performance.md (table, JSON, plot) into $(OUT)/bench/, then the sim alone.
bench: build venv
	$(VENV)/bin/lookout bench --seconds 2 --out $(OUT)/bench
	$(WORKER) bench --env pattern_base --envs 256 --seconds 5 --threads 1 --json
	$(WORKER) bench --env pattern_base_maps --envs 256 --seconds 5 --threads 1 --json
	$(CARGO) bench -p lookout-sim

clean:
	$(CARGO) clean
	rm -rf $(OUT) $(VENV)
