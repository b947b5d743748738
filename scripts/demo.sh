#!/usr/bin/env bash
# The README's first command: replay a bundled bag through the four-wheel and the
# bicycle UKF and write the estimates (MCAP), a report (JSON), a table and a plot to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
mkdir -p out
echo "Replaying bags/dlc_80kmh.mcap through both filters (the first run on a machine compiles"
echo "the filter kernels and decodes the bag first: up to two minutes; later runs take seconds)."
for model in four_wheel bicycle; do
  params=config/bmw_320i.yaml
  [ "$model" = bicycle ] && params=config/bmw_320i_bicycle.yaml
  .venv/bin/vse-replay bags/dlc_80kmh.mcap --params "$params" \
    --output "out/dlc_80kmh_${model}.mcap" --report "out/dlc_80kmh_${model}.json" \
    --plot "out/dlc_80kmh_${model}.png"
done
echo "Estimates, reports and plots are in out/ (open out/dlc_80kmh_four_wheel.png)."
