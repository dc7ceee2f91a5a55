# lookout: one entry point for a fresh machine. The dependency tree is compiled once: `build`
# compiles every target (binaries, tests, benches) in the release profile with the features
# the tests need, so `cargo test --release` and the Python tests reuse that build.
#   make demo   sets everything up and runs the main job
#   make test   sets everything up and runs every test
CARGO ?= cargo
PYTHON ?= python3
OUT ?= out
VENV := .venv
PY := $(VENV)/bin/python
WORKER := target/release/lookout-worker
STAMP := $(VENV)/.installed
# zenohd, optional: the network namespace tests (tests/netns) also run through it when it is
# there. `make test` does not build it (about 10 minutes on 2 cores); tests/netns route
# through `lookout-router`, the same Zenoh library built with the workspace.
ZENOHD := .tools/bin/zenohd

.PHONY: all build venv zenohd wheels demo demo-run test test-rust test-python bench bench-wan bench-instructions clean

all: build venv

build:
	$(CARGO) build --release --workspace --all-targets --locked

# The Python learner in a virtual environment, reinstalled when its dependencies change. pip
# builds it with maturin (learner/pyproject.toml): the codec extension lookout._wire, compiled
# from proto/ (proto/python, its own target dir), is rebuilt when the wire's Rust changes. On a
# fresh clone the venv's install has just built it: make decided to remake it before that ran,
# so the recipe looks again and builds only when a source is still newer.
WIRE_EXT := learner/lookout/_wire.abi3.so
WIRE_SOURCES := $(wildcard proto/src/*.rs proto/python/src/*.rs) proto/Cargo.toml proto/python/Cargo.toml proto/python/Cargo.lock
venv: $(STAMP) $(WIRE_EXT)
$(STAMP): learner/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e './learner[report,export,test]'
	touch $(STAMP) $(WIRE_EXT)
$(WIRE_EXT): $(WIRE_SOURCES) | $(STAMP)
	@if [ ! -e $(WIRE_EXT) ] || [ -n "$$(find $(WIRE_SOURCES) -newer $(WIRE_EXT))" ]; then \
		echo ">> rebuilding the codec extension $(WIRE_EXT)"; \
		PATH="$(abspath $(VENV))/bin:$$PATH" $(PY) -m pip install --quiet --no-deps --no-build-isolation -e ./learner && \
		touch $(WIRE_EXT); \
	fi

# Wheels into dist/: the learner (lookout, with its codec extension; built by maturin, abi3,
# one per platform), and the release binaries as platform wheels (lookout-worker with
# lookout-router, lookout-deploy) assembled from target/release by learner/tools/build_wheels.py,
# so a worker host needs no Rust.
wheels: build venv
	$(PY) learner/tools/build_wheels.py --target target/release --out dist

zenohd: $(ZENOHD)
$(ZENOHD):
	$(CARGO) install zenohd --version =1.10.2 --locked --root .tools

# The main job on one machine: train and evaluate seed 0 of the recipe grid
# (learner/lookout/commands/grids/recipe.toml: absolute_history with a 2 s phase input, the
# 2 x ball + robot confidence reward, the deploy PPO preset, 10 M steps, the revised game
# profile, 20 held-out games, played by its action mean and sampled; pinned, so it trains the
# weights docs/results.md's seed 0 has), evaluate the four baselines on the same games, and
# write the report (figures 5.1, 5.2, 5.4, 5.5, learning curve, GIF, paired "A vs B" tables
# with 95 % intervals for both action modes: the numbers docs/results.md documents). Then export the policy
# (parity-checked against torch) and play the same games with lookout-deploy, with the run's
# simulation overrides (which lookout-deploy checks against the model's record): sampling its
# actions too (its own seeded generator, so the numbers are close to Python's, not equal), then
# by its mean (the same actions as torch's to 2.4e-7), so every run proves the deploy path.
# Every command starts a local worker when none answers.
DEMO_CELL ?= absolute_history_phase2s__seed0
DEMO_GAMES := 20
LOOKOUT := $(VENV)/bin/lookout
DEMO_RUN := $(OUT)/experiments/recipe/$(DEMO_CELL)

demo:
	$(MAKE) --no-print-directory -j2 build venv
	$(MAKE) --no-print-directory demo-run

demo-run: build venv
	@mkdir -p $(OUT)
	@echo ">> [demo] 1/4 train $(DEMO_CELL) of the recipe grid (game profile) and evaluate it by its mean and sampled"
	$(LOOKOUT) experiment recipe --only $(DEMO_CELL) --out $(OUT)/experiments --namespace demo
	@echo ">> [demo] 2/4 evaluate the four baselines on the same $(DEMO_GAMES) held-out games"
	$(LOOKOUT) eval --baseline entropy --baseline static-pattern --baseline random --baseline track-search --episodes $(DEMO_GAMES) --profile game --namespace demo --out $(OUT)/eval
	@echo ">> [demo] 3/4 report, with the policy by its mean and sampled against every baseline game by game"
	$(LOOKOUT) report $(DEMO_RUN) $(OUT)/eval --profile game --actions mean,sampled --out $(OUT)/report
	@echo ">> [demo] 4/4 export the policy to ONNX and play the same $(DEMO_GAMES) games with it in Rust (lookout-deploy)"
	$(LOOKOUT) export $(DEMO_RUN) --out $(DEMO_RUN)/policy.onnx
	$(PY) -c "import json, sys; print(json.load(open(sys.argv[1]))['args']['env_overrides'] or '')" $(DEMO_RUN)/run.json > $(DEMO_RUN)/env_overrides.toml
	target/release/lookout-deploy eval --model $(DEMO_RUN)/policy.onnx --env-overrides $(DEMO_RUN)/env_overrides.toml --episodes $(DEMO_GAMES) --seed 1000000 --sampled
	target/release/lookout-deploy eval --model $(DEMO_RUN)/policy.onnx --env-overrides $(DEMO_RUN)/env_overrides.toml --episodes $(DEMO_GAMES) --seed 1000000
	@echo ">> [demo] done: $(OUT)/report/report.md"

# The venv (downloads, mostly waiting on the network and the disk) is made while cargo compiles.
test:
	$(MAKE) --no-print-directory -j2 build venv
	$(MAKE) --no-print-directory --keep-going test-rust test-python

test-rust:
	$(CARGO) test --workspace --release --locked --no-fail-fast

# The settings live in learner/pyproject.toml; --rootdir . because pytest would take learner/ as
# the root and then scope the conftest fixtures of the folders under tests/ globally (collisions).
test-python: build venv
	$(PY) -m pytest -c learner/pyproject.toml --rootdir . learner/tests tests -q

# The sweep of docs/performance.md (table, JSON, plot) into $(OUT)/bench/, then the sim alone.
bench: build venv
	$(VENV)/bin/lookout bench --seconds 2 --out $(OUT)/bench
	$(WORKER) bench --env pattern_base --envs 256 --seconds 5 --threads 1 --json
	$(WORKER) bench --env pattern_base_maps --envs 256 --seconds 5 --threads 1 --json
	$(CARGO) bench -p lookout-sim --bench step --bench camera

# Instruction counts of the env step per profile and of its components under callgrind
# (sim-server/sim/benches/instructions.rs), against the recorded baseline of main before issue
# 23 (sim-server/sim/benches/instructions_baseline.txt). iai-callgrind's runner must be the
# library's version; it is installed into ~/.cargo/bin when missing.
IAI_VERSION := 0.16.1
bench-instructions:
	@$(CARGO) install --list | grep -q '^iai-callgrind-runner v$(IAI_VERSION):' || $(CARGO) install iai-callgrind-runner --version $(IAI_VERSION) --locked
	@mkdir -p $(OUT)
	$(CARGO) bench -p lookout-sim --bench instructions | tee $(OUT)/instructions.txt
	$(PYTHON) docs/tools/instructions_table.py $(OUT)/instructions.txt sim-server/sim/benches/instructions_baseline.txt

# The WAN table of docs/performance.md into $(OUT)/bench/wan.{json,md}: delays 0,1,10,50 ms on
# the worker hosts' links (namespaces: needs root). Where the kernel has no sch_netem the links
# are a userspace NFQUEUE delay line, which needs iptables-legacy (Debian's iptables).
bench-wan: build venv
	command -v iptables-legacy >/dev/null || apt-get install -y --no-install-recommends iptables
	$(VENV)/bin/lookout bench --wan --seconds 5 --out $(OUT)/bench

clean:
	$(CARGO) clean
	rm -rf $(OUT) $(VENV)
