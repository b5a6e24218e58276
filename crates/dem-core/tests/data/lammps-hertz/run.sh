#!/bin/sh
# Regenerates the LAMMPS reference dumps of this directory (LAMMPS 29 Sep
# 2021 - Update 2, one process, a few seconds): the static case, then the
# sheared case with K = 20, 200 and 2000 steps of K·dt = 2.
set -e
cd "$(dirname "$0")"
lmp -nocite -in in.static -log log.static -screen none
for K in 20 200 2000; do
  dt=$(python3 -c "print(2.0/$K)")
  lmp -nocite -in in.sheared -var K $K -var dt $dt -log log.sheared_K$K -screen none
done
