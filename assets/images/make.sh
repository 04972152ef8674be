#!/usr/bin/env bash
# Remakes the front page's pictures (README.md) from a run of the paper's experiment:
#   table1_c_viewer.png  the rerun viewer on the recording, with its layout (headless: Mesa's
#                        Vulkan rasteriser, `apt-get install mesa-vulkan-drivers libvulkan1`;
#                        the viewer of `pip install rerun-sdk==0.36.3`)
#   table1_c_plot.png    the Fig. 5-like plot of `spg run --plot`
# Usage: assets/images/make.sh [PATH/TO/spg]   (default: target/release/spg)
set -euo pipefail
cd "$(dirname "$0")/../.."
spg=$(realpath "${1:-target/release/spg}")
work=$(mktemp -d /tmp/spg-images.XXXXXX)
trap 'rm -rf "$work"' EXIT

"$spg" run scenes/table1_c.toml --out "$work" --plot --quiet > /dev/null
cp "$work/table1_c.png" assets/images/table1_c_plot.png
# The time cursor ends at the end of the recording: the whole run's series and both circles.
WGPU_BACKEND=vulkan rerun "$work/table1_c.rrd" "$work/table1_c.rbl" --headless \
    --screenshot-to "$work/viewer.png" --window-size 1600x900
# The 3D view and the series, without the side panels' start-up notices; 1280 px wide.
python3 - "$work/viewer.png" assets/images/table1_c_viewer.png <<'PY'
import sys
from PIL import Image
shot = Image.open(sys.argv[1])
w, h = shot.size
view = shot.crop((int(0.125 * w), int(0.03 * h), int(0.79 * w), int(0.72 * h)))
view = view.resize((1280, round(1280 * view.height / view.width)), Image.LANCZOS)
view.convert("RGB").save(sys.argv[2], optimize=True)
PY
ls -l assets/images/*.png
