# The two commands of the README: `make demo` and `make test`. Both run the
# idempotent set-up first (apt packages, ONNX Runtime from its PyPI wheel).
CARGO ?= cargo

.PHONY: setup build demo test lint bench sanitize stress clean

setup:
	@bash scripts/setup.sh

build: setup
	$(CARGO) build --release

demo: build
	./target/release/sfgslam demo

test: setup
	$(CARGO) test --release

lint: setup
	$(CARGO) fmt --check
	$(CARGO) clippy --release --all-targets -- -D warnings

# The side-by-side table (off against semantic-flow with the embedded models: accuracy,
# wall time per frame, tracking time), then the per-stage micro-benchmarks.
bench: build
	bash scripts/bench-cost.sh
	$(CARGO) bench

# The C++ core under AddressSanitizer + UBSan, then ThreadSanitizer: RGB-D, stereo,
# monocular and loop-closing runs; fails on any report (OUT/sanitize.md has the table).
sanitize: setup
	bash scripts/sanitize.sh

# The reliability sweep (about an hour on 2 cores; `scripts/stress.sh --quick` for minutes).
stress: build
	bash scripts/stress.sh

clean:
	$(CARGO) clean
