#!/usr/bin/env bash
# bench/tet_peer.sh [SIZE] [IMAGE]: the VTK peer benchmark for tetrahedral meshes (issue 9). Renders
# the structured Marschner–Lobb mesh (SIZE^3 points, 6 tetrahedra per cube: 6 (SIZE-1)^3 cells;
# default 45, 511,104 cells) at IMAGE^2 (default 512) with hvr's tet-raycast (the reference) and
# tet-slice, and with VTK's projected-tetrahedra and unstructured-grid ray-cast mappers, and prints
# one markdown table: prepare ms, median frame ms, error of every image against tet-raycast.
#
# Environment: FRAMES (timed frames per method, default 5), REF_FRAMES (tet-raycast's, default 1),
# ROUNDS (tet-slice and VTK alternately this many times, default 1),
# THREADS (hvr worker threads, 0 = all cores), SLICE_SETS (extra --set for tet-slice, e.g.
# "method.step=0.25"), VTK_INTEGRATOR (default | partial | preintegration | linear), BUILD_DIR
# (default build), WORK_DIR (default $BUILD_DIR/tet-peer/SIZE-IMAGE), HVR_BUILD_LOCK (a file to
# flock around the build, for shared build trees). docs/tet-peers.md has what is matched and the results.
set -euo pipefail
cd "$(dirname "$0")/.."

size=${1:-45}
image=${2:-512}
frames=${FRAMES:-5}
ref_frames=${REF_FRAMES:-1}
rounds=${ROUNDS:-1}
threads=${THREADS:-0}
build=${BUILD_DIR:-build}
work=${WORK_DIR:-$build/tet-peer/$size-$image}
tool=$build/bench/hvr_tet_peer_tool

# As dev.sh: apt-get (through sudo when not root) only for what dpkg says is missing.
install_missing() {
  local missing=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "tet_peer.sh: installing ${missing[*]}" >&2
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}
install_missing python3-vtk9 python3-numpy xvfb xauth

lock=()
[ -n "${HVR_BUILD_LOCK:-}" ] && lock=(flock "$HVR_BUILD_LOCK")
"${lock[@]}" cmake --build "$build" -j "$(nproc)" --target hvr_tet_peer_tool >/dev/null

mkdir -p "$work"
cat >"$work/scene.json" <<EOF
{
  "mesh": {"phantom": "structured", "size": $size, "split": 6, "field": "marschner-lobb"},
  "transfer_function": {"points": [[0.0, 0.0, 0.0, 0.0, 0.0], [0.3, 0.2, 0.4, 1.0, 0.0],
                                   [0.5, 1.0, 0.9, 0.5, 0.1], [0.7, 1.0, 0.4, 0.1, 0.3],
                                   [1.0, 1.0, 0.2, 0.1, 0.5]]},
  "camera": {"azimuth": 30, "elevation": 20},
  "image": {"width": $image, "height": $image}
}
EOF

load_before=$(cut -d' ' -f1-3 /proc/loadavg)
echo "tet_peer.sh: mesh $size^3 points, image ${image}^2, $frames timed frames x $rounds round(s); work folder $work" >&2
"$tool" export "$work/scene.json" "$work" >"$work/export.json"
# The reference also as an 8-bit PNG: what any 8-bit framebuffer loses to rounding alone.
"$tool" render "$work/scene.json" tet-raycast "$work/tet-raycast.exr" --also "$work/tet-raycast-8bit.png" \
  --frames "$ref_frames" --threads "$threads" >"$work/tet-raycast.json"
slice_sets=()
for s in ${SLICE_SETS:-}; do slice_sets+=(--set "$s"); done
# Rounds alternate tet-slice and VTK, so that on a shared machine both see the same load; the table
# takes the median of all frames of all rounds. Every round draws the same images.
hvr_rows=() vtk_rows=()
for round in $(seq 1 "$rounds"); do
  "$tool" render "$work/scene.json" tet-slice "$work/tet-slice.exr" --frames "$frames" --threads "$threads" \
    "${slice_sets[@]}" >"$work/tet-slice.$round.json"
  xvfb-run -a python3 bench/peers/vtk_tet_peer.py render --view "$work/view.json" --out "$work" --frames "$frames" \
    --integrator "${VTK_INTEGRATOR:-default}" >&2
  mv "$work/vtk.json" "$work/vtk.$round.json"
  hvr_rows+=(--hvr "hvr tet-slice=$work/tet-slice.$round.json")
  vtk_rows+=(--vtk "$work/vtk.$round.json")
done
"$tool" compare "$work/tet-raycast.exr" "$work/tet-raycast-8bit.png" "$work/tet-slice.exr" "$work/vtk-pt.png" \
  "$work/vtk-raycast.png" --label tet-raycast >"$work/compare.json"

echo "mesh: $(python3 -c "import json; e=json.load(open('$work/export.json')); print('%d cells, %d points' % (e['cells'], e['points']))"), image ${image}x${image}, $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')), load average before/after: $load_before / $(cut -d' ' -f1-3 /proc/loadavg)"
echo
python3 bench/peers/vtk_tet_peer.py table --hvr "hvr tet-raycast=$work/tet-raycast.json" \
  --image "tet-raycast rounded to 8 bits=$work/tet-raycast-8bit.png" "${hvr_rows[@]}" "${vtk_rows[@]}" \
  --compare "$work/compare.json"
