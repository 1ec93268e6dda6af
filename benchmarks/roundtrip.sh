#!/usr/bin/env bash
# Round trip mesh -> sirvdb mesh2vdb -> vdb2mesh -> sirvdb eval against the input, for
# every mesh of a folder, resolution and sign method. Writes one TSV row per run and
# prints median / worst Chamfer-L1 and F-score per (K, sign), for watertight and open
# meshes separately.
# usage: benchmarks/roundtrip.sh [--dir DIR] [--res "128 256 512"] [--signs "pseudonormal rays-notrim"]
#                                [--out FILE.tsv] [--sirvdb PATH]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir="$root/../shared/meshes/test"
res="128 256 512"
signs="pseudonormal"
out="$root/benchmarks/out/roundtrip.tsv"
sirvdb="$root/build/sirvdb"
while [ $# -gt 0 ]; do
  case $1 in
    --dir) dir=$2; shift 2 ;;
    --res) res=$2; shift 2 ;;
    --signs) signs=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
    *) echo "roundtrip.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
manifest="$dir/../manifest.tsv"
mkdir -p "$(dirname "$out")"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
printf 'mesh\twatertight\tfaces\tres\tsign\tvoxels\tvdb_bytes\tchamfer_l1\tfscore\tsurface_chamfer_l1\tsurface_fscore\tsurface_hausdorff\tsurface_precision\tsurface_recall\tsurface_test_to_ref\tsurface_hausdorff_test_to_ref\n' >"$out"
meshes=("$dir"/*.ply "$dir"/*.obj "$dir"/*.off "$dir"/*.stl)
total=0
for m in "${meshes[@]}"; do [ -e "$m" ] && total=$((total + 1)); done
i=0
for m in "${meshes[@]}"; do
  [ -e "$m" ] || continue
  i=$((i + 1))
  name=$(basename "$m")
  wt=$(awk -F'\t' -v f="$name" '{n=split($2,a,"/"); if (a[n]==f) print $9}' "$manifest" 2>/dev/null | head -1)
  [ -n "$wt" ] || wt="?"
  for k in $res; do
    for s in $signs; do
      # a sign method NAME-notrim also keeps the points past open boundaries
      flags=(--sign "${s%-notrim}")
      [ "$s" = "${s%-notrim}" ] || flags+=(--no-trim)
      if ! "$sirvdb" mesh2vdb "$m" "$tmp/a.vdb" --res "$k" "${flags[@]}" >"$tmp/m2v.txt" 2>&1; then
        echo "[$i/$total] $name K=$k $s: mesh2vdb failed: $(cat "$tmp/m2v.txt")" >&2; continue
      fi
      "$sirvdb" vdb2mesh "$tmp/a.vdb" "$tmp/a.ply" --quiet
      "$sirvdb" eval "$m" "$tmp/a.ply" --json >"$tmp/e.json"
      get() { sed -n "s/^  \"$1\": \([^,]*\),\{0,1\}$/\1/p" "$tmp/e.json"; }
      vox=$(sed -n 's/.* -> \([0-9]*\) voxels.*/\1/p' "$tmp/m2v.txt")
      printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$wt" "$(get ref_faces)" \
        "$k" "$s" "$vox" "$(stat -c %s "$tmp/a.vdb")" "$(get chamfer_l1)" "$(get fscore)" "$(get surface_chamfer_l1)" \
        "$(get surface_fscore)" "$(get surface_hausdorff)" "$(get surface_precision)" "$(get surface_recall)" \
        "$(get surface_chamfer_test_to_ref)" "$(get surface_hausdorff_test_to_ref)" >>"$out"
    done
  done
  printf '\r[%d/%d] %s          ' "$i" "$total" "$name" >&2
done
echo >&2
bash "$root/benchmarks/roundtrip_summary.sh" "$out"
