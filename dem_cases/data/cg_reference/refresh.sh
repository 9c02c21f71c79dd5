#!/usr/bin/env bash
# Refresh the committed reference fields of `dcw cg --check` ON PURPOSE (after an intended change
# of the coarse-graining results). Run from this directory; commit the new *.fields.h5 files together
# with the code change and say why in the commit message. The two run stores are committed data
# and are NOT regenerated here; they came from
#   dcw dem inclined --size small --set material=glass --out incl0   (LIGGGHTS 3.8.0, 268 particles, 6 frames)
#   dcw dem tube --size small --out tube0                             (216 particles, mesh wall, 5 frames)
#
#   ./refresh.sh --sidecars   only writes the *.fields.xdmf sidecars again from the committed
#                             *.fields.h5 (after a change of the sidecar format; the HDF5 files
#                             stay byte-identical), naming their HDF5 file by its bare name so
#                             that they move with the checkout
set -euo pipefail
if [ "${1:-}" = "--sidecars" ]; then
  PY=${PY:-python}
  exec "$PY" -c 'import sys; from dem_cases.fields_io import rewrite_sidecar
for f in sys.argv[1:]: print("wrote", rewrite_sidecar(f, relative=True))' *.fields.h5
fi
DCW=${DCW:-dcw}
ALL=density,volume_fraction,momentum,velocity,kinetic_stress,contact_stress,boundary_force
$DCW cg inclined_small.run.h5 --geometry profile:z --kernel lucy --width 1d --fields $ALL --out profile_z_lucy.fields.h5
$DCW cg inclined_small.run.h5 --geometry plane:xz --bins 12,30 --kernel gauss --width 0.5d --average time \
    --fields density,velocity,kinetic_stress,contact_stress,boundary_force --out plane_xz_gauss_time.fields.h5
$DCW cg inclined_small.run.h5 --geometry volume --kernel heaviside --width 1d --sampling node --bins 6,5,16 \
    --frames 0:2 --fields density,momentum,contact_stress --out volume_heaviside_node.fields.h5
$DCW cg tube_small.run.h5 --geometry radial:z --kernel lucy --width 1.5d --kinetic-velocity particle \
    --fields $ALL --out radial_lucy.fields.h5
$DCW cg tube_small.run.h5 --geometry rz:z --bins 12,8 --kernel lucy --width 1d --average time \
    --fields density,velocity,kinetic_stress,contact_stress --out rz_lucy_time.fields.h5
PY=${PY:-$(dirname "$(command -v "$DCW")")/python} "$0" --sidecars
