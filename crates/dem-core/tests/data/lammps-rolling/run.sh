#!/bin/sh
# Regenerates the reference data in this directory (1 process, ~1 s).
set -e
cd "$(dirname "$0")"
lmp -nocite -in in.rolling -var K 20 -var dt 0.1 -var W 0.02 -log log.rolling_K20 -screen none
