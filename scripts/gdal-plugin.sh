#!/usr/bin/env bash
# Builds the GDAL driver plugin target/gdal-plugins/gdal_ODTL.so: the C API
# (crates/odetlap-c, release) linked statically into the C++ shim gdal/odtl_driver.cpp,
# against the system GDAL (Debian: apt-get install libgdal-dev gdal-bin python3-gdal).
#
#   bash scripts/gdal-plugin.sh
#   GDAL_DRIVER_PATH=target/gdal-plugins gdalinfo x.odtl
#
# ODETLAP_PLUGIN_PROFILE=dev links the dev build instead of the release one (what
# scripts/test.sh does, to reuse what the tests compile).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v gdal-config > /dev/null; then
  echo "gdal-config not found: install GDAL's development files (Debian: apt-get install libgdal-dev gdal-bin)" >&2
  exit 1
fi
target=${CARGO_TARGET_DIR:-target}
profile=${ODETLAP_PLUGIN_PROFILE:-release}
cargo build --profile "$profile" --locked -p odetlap-c
lib_dir=$target/$profile
[ "$profile" = dev ] && lib_dir=$target/debug
mkdir -p "$target/gdal-plugins"
# The Rust library's symbols stay inside the plugin: only GDALRegister_ODTL is exported.
echo '{ global: GDALRegister_ODTL; local: *; };' > "$target/gdal-plugins/exports.map"
${CXX:-g++} -std=c++17 -O2 -fPIC -shared -Wall -Wextra \
  -I crates/odetlap-c/include $(gdal-config --cflags) \
  gdal/odtl_driver.cpp "$lib_dir/libodetlap_c.a" \
  -Wl,--version-script="$target/gdal-plugins/exports.map" -Wl,--gc-sections \
  $(gdal-config --libs) -lpthread -ldl -lm \
  -o "$target/gdal-plugins/gdal_ODTL.so"
echo "built $target/gdal-plugins/gdal_ODTL.so ($profile build, GDAL $(gdal-config --version))"
