# The two entry points of the README. Both create .venv and install everything first.
.PHONY: venv demo test lint benchmark bags accuracy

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
	.venv/bin/vse-benchmark --json out/benchmark.json

# Regenerate bags/ bit-for-bit from their seeds.
bags: venv
	.venv/bin/vse-make-sample-bags --output-dir bags

# The README's accuracy tables: every sample bag, both filters, with and without the velocity sensor.
accuracy: venv
	mkdir -p out
	.venv/bin/vse-replay bags/*.mcap --params config/bmw_320i.yaml --report out/accuracy_four_wheel.json --plot out/four_wheel
	.venv/bin/vse-replay bags/*.mcap --params config/bmw_320i_bicycle.yaml --report out/accuracy_bicycle.json --plot out/bicycle
	.venv/bin/vse-replay bags/*.mcap --params config/bmw_320i.yaml --set measure_velocity=true --report out/accuracy_four_wheel_velocity.json --plot out/four_wheel_velocity
	.venv/bin/vse-replay bags/*.mcap --params config/bmw_320i_bicycle.yaml --set measure_velocity=true --report out/accuracy_bicycle_velocity.json --plot out/bicycle_velocity
