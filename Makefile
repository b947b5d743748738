# The two entry points of the README. Both create .venv and install everything first.
.PHONY: venv demo test lint colcon-check benchmark bags

venv:
	bash scripts/setup_venv.sh

# Replay a bundled bag: report, table and plot under out/.
demo: venv
	bash scripts/demo.sh

# The whole suite: ruff, pytest, and a real colcon build of the package.
test: venv lint
	.venv/bin/python -m pytest -q test
	bash scripts/colcon_check.sh

lint: venv
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .

benchmark: venv
	.venv/bin/vse-benchmark

# Regenerate bags/ bit-for-bit from their seeds.
bags: venv
	.venv/bin/vse-make-sample-bags --output-dir bags
