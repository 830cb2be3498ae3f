#!/usr/bin/env bash
# Browser check of a short trial's recording: install Chromium (and Mesa's software
# GL, which the check prefers to Chromium's SwiftShader: 3-5 times less browser CPU here) when
# missing, record an 8 s trial with `lasertwin run`'s recorder, open it in Rerun's bundled web
# viewer in headless Chromium and check the screenshots (heat in the footprint, plots drawn, no
# empty view), failing unless it is fully drawn within BROWSER_MAX_S seconds of opening (default 30).
# Usage: tools/ci_browser_check.sh [OUT_DIR]   (inside the project's venv)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-results/ci-browser}"
if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1; then
  echo "== installing Chromium (apt) =="
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
if ! grep -q libEGL_mesa <<<"$(ldconfig -p 2>/dev/null || true)"; then  # listing read whole: no broken pipe under pipefail
  echo "== installing Mesa's EGL and software GL (apt) =="
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
fi
mkdir -p "$out"
echo "== recording an 8 s trial =="
python - "$out/short.rrd" <<'PY'
import sys
from dataclasses import replace
from pathlib import Path

from lasertwin.apps import viz
from lasertwin.apps.study import StudyConfig, plan_trials, run_recorded
from lasertwin.apps.trial import Profile, SpotTaskConfig

spec = plan_trials(StudyConfig(tissues=("gelatin",), trials=1))[0]
config = replace(spec.config, task=SpotTaskConfig(Profile(target_c=50.0, ramp_s=3.0, hold_s=5.0)))
result, path = run_recorded(config, viz.ViewerOptions(save=Path(sys.argv[1])))
print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB), status {result.status}")
PY
echo "== browser check =="
python tools/screenshot_recording.py "$out/short.rrd" --out "$out/shots" --times 3,8 --hot 3,8 --max-s "${BROWSER_MAX_S:-30}"
