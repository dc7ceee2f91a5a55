# lookout: one entry point for a fresh machine.
#   make demo   builds everything and runs the main job
#   make test   builds everything and runs every test
CARGO ?= cargo
OUT ?= out
WORKER := target/release/lookout-worker

.PHONY: all build demo test bench clean

all: build

build:
	$(CARGO) build --release --workspace --locked

demo: build
	@mkdir -p $(OUT)
	@echo ">> [demo] baselines on 10 seeded games, default profile (thesis)"
	$(WORKER) baselines --env position_base --episodes 10 --seed 0 --png $(OUT)/demo.png
	@echo ">> [demo] the same games, reference profile (the author's code)"
	$(WORKER) baselines --env position_base --episodes 10 --seed 0 --profile reference
	@echo ">> [demo] simulation speed"
	$(WORKER) bench --env pattern_base --envs 64 --seconds 3
	$(WORKER) bench --env pattern_base_maps --envs 64 --seconds 3

test:
	$(CARGO) test --workspace --locked

bench: build
	$(WORKER) bench --env pattern_base --envs 256 --seconds 5 --threads 1 --json
	$(WORKER) bench --env pattern_base_maps --envs 256 --seconds 5 --threads 1 --json
	$(CARGO) bench -p lookout-sim

clean:
	$(CARGO) clean
	rm -rf $(OUT)
