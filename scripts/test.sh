#!/usr/bin/env bash
# The test command of the README: installs what the tests need, then runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${EMBODIED_NAV_SHARED_SAMPLES:-}" ] && [ -d ../shared/reference/samples ]; then
  export EMBODIED_NAV_SHARED_SAMPLES="$(cd ../shared/reference/samples && pwd)"
fi
if [ -z "${EMBODIED_NAV_SHARED_MODELS:-}" ] && [ -d ../shared/models ]; then
  export EMBODIED_NAV_SHARED_MODELS="$(cd ../shared/models && pwd)"
fi
cargo test --locked "$@"
