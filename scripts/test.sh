#!/usr/bin/env bash
# The tests, Rust and Python, in one command:
#   0. where GDAL's development files are (gdal-config), the GDAL driver plugin
#      (scripts/gdal-plugin.sh, dev build), which the CLI tests drive through GDAL's
#      tools; without them those tests are skipped with a message;
#   1. `cargo test` of the library and the CLI with the `research` feature (the paper's
#      and the fitted method), then `cargo test --workspace --locked` (the library, the
#      raster crate, the CLI as users get them: format 1 alone);
#   2. the Python package built into a virtual environment (`target/py-test-venv`, or
#      $ODETLAP_VENV) with what its tests need from PyPI (tests/requirements.txt; pip
#      fetches maturin to build it), then its tests under pytest.
# The extension is built with the dev profile into the workspace's target folder, so it
# reuses what step 1 compiled (`pip install ./crates/odetlap-py` builds the release one).
# Tests that need the shared DEM corpus read ODETLAP_DATA and are skipped without it.
# Arguments go to `cargo test` (e.g. `bash scripts/test.sh -p odetlap`); ODETLAP_SKIP_PY=1
# runs the Rust tests only.
set -euo pipefail
# The tests run inside each crate's folder: a relative ODETLAP_DATA is made absolute
# against the caller's folder before anything changes it.
if [ -n "${ODETLAP_DATA:-}" ] && [ -d "$ODETLAP_DATA" ]; then
  ODETLAP_DATA="$(cd "$ODETLAP_DATA" && pwd)"
  export ODETLAP_DATA
fi
cd "$(dirname "$0")/.."

if command -v gdal-config > /dev/null && command -v gdalinfo > /dev/null; then
  echo "== the GDAL driver plugin (GDAL $(gdal-config --version))"
  ODETLAP_PLUGIN_PROFILE=dev bash scripts/gdal-plugin.sh
  export ODETLAP_GDAL_PLUGINS="$PWD/${CARGO_TARGET_DIR:-target}/gdal-plugins"
else
  echo "== GDAL driver tests skipped: no gdal-config/gdalinfo (Debian: apt-get install libgdal-dev gdal-bin python3-gdal)"
fi

echo "== cargo test, the library and the CLI with the research methods (--features odetlap-cli/research)"
cargo test -p odetlap -p odetlap-cli --features odetlap-cli/research --locked "$@"
# Last, so target/debug/odetlap (which the Python tests run) is the build users get.
echo "== cargo test --workspace (the build users get: .odtl format 1 alone)"
cargo test --workspace --locked "$@"

if [ -n "${ODETLAP_SKIP_PY:-}" ]; then
  echo "== Python tests skipped (ODETLAP_SKIP_PY)"
  exit 0
fi
echo "== Python package (crates/odetlap-py)"
python=${PYTHON:-python3}
venv=${ODETLAP_VENV:-target/py-test-venv}
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip install -q -r crates/odetlap-py/tests/requirements.txt
export CARGO_TARGET_DIR="$PWD/target"
MATURIN_PEP517_ARGS="--profile dev --locked" \
  "$venv/bin/python" -m pip install -q --force-reinstall --no-deps ./crates/odetlap-py
echo "== pytest"
"$venv/bin/python" -m pytest crates/odetlap-py/tests -ra
