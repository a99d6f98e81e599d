# Sourced by scripts/demo.sh and scripts/paper.sh from the repository root: sets `silo` to the
# binary to run. $SILO_BIN (developers: an already built binary) skips the set-up and the build;
# otherwise the Debian packages (scripts/setup.sh) and the release build.
if [ -n "${SILO_BIN:-}" ]; then
  silo=$(realpath "$SILO_BIN")
else
  bash scripts/setup.sh
  cmake --preset release >/dev/null
  cmake --build --preset release --target silo
  silo="$(pwd)/build/release/app/silo"
fi
