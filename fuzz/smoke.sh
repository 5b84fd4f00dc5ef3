#!/usr/bin/env bash
# The fuzz targets kept alive: built with libFuzzer's coverage instrumentation on the
# stable toolchain alone (the flags `cargo fuzz build` passes, without a sanitizer, so no
# nightly flag is needed and cargo-fuzz need not be installed), then each run on a fixed
# number of inputs from a fixed seed, starting from its seed corpus. A crash fails the
# script and leaves the input under $FUZZ_OUT (default: a temporary folder). Longer runs:
# fuzz/README.md.
#
#   bash fuzz/smoke.sh     # 10,000 inputs a target; 1,000 for roundtrip, 300 for hgt
#                          # (whole 1201x1201 tiles); FUZZ_RUNS=N: N for every target
set -euo pipefail
cd "$(dirname "$0")"

# Inputs for `target`: 1 to 12 seconds each on a 2-core machine (CI's time is short; the
# long runs are fuzz/README.md's).
runs_for() {
  if [ -n "${FUZZ_RUNS:-}" ]; then echo "$FUZZ_RUNS"; return; fi
  case "$1" in
    hgt) echo 300 ;;
    roundtrip) echo 1000 ;;
    *) echo 10000 ;;
  esac
}
out=${FUZZ_OUT:-$(mktemp -d)}
triple=$(rustc -vV | sed -n 's/^host: //p')

flags="-Cpasses=sancov-module"
for f in level=4 inline-8bit-counters pc-table trace-compares; do
  flags="$flags -Cllvm-args=-sanitizer-coverage-$f"
done
case "$triple" in
  *-linux-*) flags="$flags -Cllvm-args=-sanitizer-coverage-stack-depth" ;;
esac
flags="$flags --cfg fuzzing -Cdebug-assertions"

echo "building the fuzz targets ($triple)"
# Without debug info (fuzz/Cargo.toml keeps it for `cargo fuzz`), at opt-level 1 but for
# odetlap's own crates (3), and faer's kernels for scalar types odetlap never uses at 0: a
# faster build for CI; a crash here is replayed from its input under `cargo fuzz run`.
no_opt=""
for p in nano-gemm-f32 nano-gemm-c32 nano-gemm-c64 gemm-f32 gemm-c32 gemm-c64; do
  no_opt="$no_opt --config profile.release.package.$p.opt-level=0"
done
# shellcheck disable=SC2086
RUSTFLAGS="$flags" CARGO_PROFILE_RELEASE_DEBUG=false cargo build --release --locked \
  --target "$triple" --bins --target-dir target/smoke \
  --config profile.release.opt-level=1 \
  --config profile.release.package.odetlap.opt-level=3 \
  --config profile.release.package.odetlap-raster.opt-level=3 $no_opt
bin=target/smoke/$triple/release

# Seed corpora, copied so libFuzzer never writes into the repository.
seeds() {
  local target=$1 dir=$out/seeds-$1
  mkdir -p "$dir"
  cp regressions/"$target"/* "$dir"/ 2>/dev/null || true
  case "$target" in
    decode) cp ../crates/odetlap/tests/golden/*.odtl "$dir"/ ;;
    geotiff) cp ../testdata/*.tif "$dir"/ ;;
  esac
  echo "$dir"
}

for target in decode geotiff asc hgt native roundtrip; do
  runs=$(runs_for "$target")
  corpus=$out/corpus-$target
  mkdir -p "$corpus" "$out/crash-$target"
  echo "fuzzing $target: $runs inputs"
  status=0
  "$bin/$target" -runs="$runs" -seed=1 -max_len=8192 -timeout=60 -rss_limit_mb=2048 \
    -artifact_prefix="$out/crash-$target/" -print_final_stats=1 \
    "$corpus" "$(seeds "$target")" > "$out/$target.log" 2>&1 || status=$?
  grep -E '^(stat::number_of_executed_units|stat::peak_rss_mb|Done)' "$out/$target.log" || true
  if [ "$status" -ne 0 ]; then
    tail -30 "$out/$target.log" >&2
    echo "fuzz target $target failed (exit $status); its input is in $out/crash-$target" >&2
    exit 1
  fi
done
echo "fuzz targets: built and ran, no crash"
