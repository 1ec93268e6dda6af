#!/usr/bin/env bash
# Rate-distortion of sirvdb against its peers, side by side on the same meshes and machine.
# For every mesh of a folder and every rate point of every codec it writes one TSV row:
#   mesh category faces codec setting bytes enc_s dec_s  + both protocols of `sirvdb eval`
#   against the original mesh (paper: chamfer_l1 fscore normal_consistency hausdorff;
#   surface: surface_chamfer_l1 surface_fscore surface_hausdorff)
# Codecs (setting column in brackets):
#   sirvdb:MODEL  sirvdb compress/decompress --model MODEL, for every model of --models [K of --res];
#                 a variable-rate model given as MODEL@R1,R2,... runs at each rate position
#                 R (compress --rate R) as its own curve, sirvdb:MODEL/rR; with --efforts
#                 "0 3 9", every encoder effort (compress --effort N) as its own curve,
#                 sirvdb:MODEL/eN (BD-rate of one against another: bdrate bd --test)
#   draco         draco_encoder -qp Q -cl 10, decoded by draco_decoder [Q]
#   vdb           our narrow band (sirvdb mesh2vdb) stored natively by OpenVDB with its
#                 default compression (blosc), decoded by sirvdb vdb2mesh [K of --vdb-res]
#   vdb-half      the same grid rewritten by vdb_tool with 16-bit floats (codec=blosc bits=16) [K]
#   nvdb          the same grid as NanoVDB with adaptive bit width (vdb_tool bits=N, absolute
#                 tolerance --nvdb-tol voxels, codec=blosc), read back by vdb_tool [K]
#   floor         the mesh against itself: the paper protocol's sampling floor (no rate)
#   sirvdb:best   with several models: all their points together (setting MODEL@K), the
#                 curve of a user who picks the best model and K for each size
# Default grid: K 64 96 128 192 256 per model (64 and 96: the low-rate end, where Draco's
# qp 6-7 files of small meshes are; they add about 17% to the run), native VDB at K 128 256.
# K 384 and 512 are there (--res "64 96 128 192 256 384 512" --vdb-res "128 256 512") but
# cost about 4x the run time
# here (the network's work grows with K^2).
# Encode/decode seconds are the wall time of the commands (mesh file -> compressed file ->
# mesh file). All decoded meshes of a mesh are evaluated by one `sirvdb eval REF TEST...`
# (the reference sampled and indexed once; the same figures as one call per row).
# Then prints the summary and the BD-rate tables (benchmarks/bdrate.c).
#
# usage: benchmarks/rd.sh [--dir DIR] [--models "default m.snc ..."] [--res "64 96 128 192 256"]
#          [--vdb-res "128 256"] [--qp "6 7 8 9 10 11 12 13 14"] [--codecs "sirvdb draco vdb vdb-half nvdb"]
#          [--meshes N] [--jobs N] [--samples N] [--nvdb-tol T] [--quick] [--out FILE.tsv]
#          [--efforts "0 3 9"] [--sirvdb PATH] [--bdrate PATH] [--device D] [MESH...]
#   MESH...: these meshes instead of the folder (category from the manifest next to their folder)
#   --quick: 4 meshes of different sizes, K 128 256, qp 7 10 13 (for day-to-day use)
#   --jobs: meshes run in parallel (default: the number of cores)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir="$root/../shared/meshes/test"
models="default"
efforts="0"
res="64 96 128 192 256"
vdb_res="128 256"
qps="6 7 8 9 10 11 12 13 14"
codecs="sirvdb draco vdb vdb-half nvdb"
max_meshes=0
jobs=$(nproc)
samples=100000
nvdb_tol=0.1
quick=0
out="$root/benchmarks/out/rd.tsv"
sirvdb="$root/build/sirvdb"
bdrate=""
device=""
args=()
vdb_res_set=0
res_set=0
qp_set=0
while [ $# -gt 0 ]; do
  case $1 in
    --dir) dir=$2; shift 2 ;;
    --models) models=$2; shift 2 ;;
    --efforts) efforts=$2; shift 2 ;;
    --res) res=$2; res_set=1; shift 2 ;;
    --vdb-res) vdb_res=$2; vdb_res_set=1; shift 2 ;;
    --qp) qps=$2; qp_set=1; shift 2 ;;
    --codecs) codecs=$2; shift 2 ;;
    --meshes) max_meshes=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --samples) samples=$2; shift 2 ;;
    --nvdb-tol) nvdb_tol=$2; shift 2 ;;
    --quick) quick=1; shift ;;
    --out) out=$2; shift 2 ;;
    --sirvdb) sirvdb=$2; shift 2 ;;
    --bdrate) bdrate=$2; shift 2 ;;
    --device) device=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) echo "rd.sh: unknown option $1" >&2; exit 2 ;;
    *) args+=("$1"); shift ;;
  esac
done
if [ $quick = 1 ]; then
  # fewer points, unless given explicitly
  [ $res_set = 1 ] || res="128 256"
  [ $qp_set = 1 ] || qps="7 10 13"
  [ $vdb_res_set = 1 ] || vdb_res="128 256"
fi

[ -x "$sirvdb" ] || { echo "rd.sh: no sirvdb binary at $sirvdb (build it, or pass --sirvdb)" >&2; exit 1; }
if [ -z "$bdrate" ]; then
  for b in "$(dirname "$sirvdb")/benchmarks/bdrate" "$root/build/benchmarks/bdrate" "$root/build-rd/benchmarks/bdrate"; do
    [ -x "$b" ] && { bdrate=$b; break; }
  done
fi
has() { case " $codecs " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }
if has draco && ! command -v draco_encoder >/dev/null; then
  echo "rd.sh: draco_encoder not installed (Debian package draco); skipping Draco" >&2; codecs=${codecs//draco/}
fi
if ! command -v vdb_tool >/dev/null; then
  echo "rd.sh: vdb_tool not installed (libopenvdb-tools); skipping vdb-half and nvdb" >&2
  codecs=${codecs//vdb-half/}; codecs=${codecs//nvdb/}
fi
manifest="$dir/../manifest.tsv"
[ -f "$manifest" ] || manifest=/dev/null
meshes=("${args[@]}")
[ ${#meshes[@]} -eq 0 ] || { dir=$(dirname "${meshes[0]}"); manifest="$dir/../manifest.tsv"; [ -f "$manifest" ] || manifest=/dev/null; }
[ ${#meshes[@]} -gt 0 ] || for m in "$dir"/*.ply "$dir"/*.obj "$dir"/*.off "$dir"/*.stl; do [ -e "$m" ] && meshes+=("$m"); done
[ ${#meshes[@]} -gt 0 ] || { echo "rd.sh: no meshes in $dir" >&2; exit 1; }
if [ $quick = 1 ] && [ "$max_meshes" = 0 ]; then
  # four meshes of different sizes: spread over the face-count order
  mapfile -t sorted < <(for m in "${meshes[@]}"; do
    f=$(awk -F'\t' -v f="$(basename "$m")" '{n=split($2,a,"/"); if (a[n]==f) print $8}' "$manifest" | head -1)
    [ -n "$f" ] || f=$(stat -c %s "$m"); echo "$f $m"; done | sort -n | cut -d' ' -f2-)
  n=${#sorted[@]}
  meshes=()
  for q in 0 1 2 3; do meshes+=("${sorted[$(( (n - 1) * q / 3 ))]}"); done
  mapfile -t meshes < <(printf '%s\n' "${meshes[@]}" | awk '!s[$0]++')
elif [ "$max_meshes" -gt 0 ]; then
  meshes=("${meshes[@]:0:$max_meshes}")
fi
mkdir -p "$(dirname "$out")"
parts="$out.parts"
rm -rf "$parts"; mkdir -p "$parts"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cols='mesh\tcategory\tfaces\tcodec\tsetting\tbytes\tenc_s\tdec_s\tchamfer_l1\tfscore\tnormal_consistency\thausdorff\tsurface_chamfer_l1\tsurface_fscore\tsurface_hausdorff\n'
devopt=()
[ -z "$device" ] || devopt=(--device "$device")
. "$root/benchmarks/common.sh"
sub() { awk -v a="$1" -v b="$2" 'BEGIN{printf "%.4f", a - b}'; }
add() { awk -v a="$1" -v b="$2" 'BEGIN{printf "%.4f", a + b}'; }

# one mesh: all codecs and rate points, rows into $parts/NAME.tsv
run_mesh() {
  local m=$1 name t cat faces row tf tsv
  name=$(basename "$m")
  t="$work/${name%.*}"; mkdir -p "$t"
  tsv="$parts/${name%.*}.tsv"; : >"$tsv"
  cat=$(awk -F'\t' -v f="$name" '{n=split($2,a,"/"); if (a[n]==f) print $3}' "$manifest" | head -1)
  [ -n "$cat" ] || cat="?"
  faces=$(awk -F'\t' -v f="$name" '{n=split($2,a,"/"); if (a[n]==f) print $8}' "$manifest" | head -1)
  if [ -z "$faces" ]; then faces=$("$sirvdb" info "$m" 2>/dev/null | sed -n 's/.* \([0-9]*\) faces.*/\1/p' | head -1); fi
  [ -n "$faces" ] || faces=NA
  # row CODEC SETTING BYTES ENC DEC DECODED_MESH: the decoded mesh is kept (moved aside)
  # and evaluated with all the others of this mesh by one `sirvdb eval` at the end, which
  # samples and indexes the reference once (same figures as one call per row)
  local nrows=0
  row() {
    local kept=""
    if [ -n "$6" ] && [ -s "$6" ]; then
      nrows=$((nrows + 1))
      if [ "$6" = "$m" ]; then kept=$m; else kept="$t/row$nrows.${6##*.}"; mv "$6" "$kept"; fi
    else
      echo "rd.sh: $name $1 $2: no decoded mesh" >&2
    fi
    printf "%s\t%s\t%s\t%s\t%s\t%s\n" "$1" "$2" "$3" "$4" "$5" "$kept" >>"$t/rows"
  }
  row floor 0 NA NA NA "$m"
  local model k q t0 t1 t2 enc dec vs tol
  if has sirvdb; then
    local spec rate rates rateopt
    for spec in $models; do
      model=${spec%@*}
      rates=-
      [ "$spec" = "$model" ] || rates=${spec#*@}
      for rate in ${rates//,/ }; do
      for eff in $efforts; do
      local label="sirvdb:$(basename "${model%.snc}")"
      rateopt=()
      if [ "$rate" != - ]; then label="$label/r$rate"; rateopt=(--rate "$rate"); fi
      [ "$efforts" = 0 ] || label="$label/e$eff"
      for k in $res; do
        rm -f "$t/s.sirz" "$t/s.ply"
        t0=$(now)
        if "$sirvdb" compress "$m" "$t/s.sirz" --res "$k" --model "$model" --effort "$eff" "${rateopt[@]}" "${devopt[@]}" >"$t/c.txt" 2>&1; then
          t1=$(now)
          ! grep -q 'untrained placeholder' "$t/c.txt" || echo "$label" >>"$parts/untrained.list"
          "$sirvdb" decompress "$t/s.sirz" "$t/s.ply" --model "$model" "${devopt[@]}" >"$t/d.txt" 2>&1 || true
          t2=$(now)
          row "$label" "$k" "$(stat -c %s "$t/s.sirz")" "$(sub "$t1" "$t0")" "$(sub "$t2" "$t1")" "$t/s.ply"
        else
          echo "rd.sh: $name $label K=$k: compress failed: $(tail -1 "$t/c.txt")" >&2
        fi
      done
      done
      done
    done
  fi
  if has draco; then
    case $name in
      *.ply|*.obj) for q in $qps; do
          rm -f "$t/d.drc" "$t/d.ply"
          t0=$(now)
          if draco_encoder -i "$m" -o "$t/d.drc" -qp "$q" -cl 10 >"$t/de.txt" 2>&1; then
            t1=$(now)
            draco_decoder -i "$t/d.drc" -o "$t/d.ply" >"$t/dd.txt" 2>&1 || true
            t2=$(now)
            row draco "$q" "$(stat -c %s "$t/d.drc")" "$(sub "$t1" "$t0")" "$(sub "$t2" "$t1")" "$t/d.ply"
          else
            echo "rd.sh: $name draco qp=$q: $(tail -1 "$t/de.txt")" >&2
          fi
        done ;;
      *) echo "rd.sh: $name: Draco reads only PLY/OBJ, skipped" >&2 ;;
    esac
  fi
  if has vdb || has vdb-half || has nvdb; then
    for k in $vdb_res; do
      rm -f "$t/v.vdb" "$t/v.ply"
      t0=$(now)
      "$sirvdb" mesh2vdb "$m" "$t/v.vdb" --res "$k" >"$t/m2v.txt" 2>&1 || { echo "rd.sh: $name mesh2vdb K=$k failed" >&2; continue; }
      t1=$(now)
      enc=$(sub "$t1" "$t0")
      vs=$(sed -n 's/.*voxel size \([0-9.e+-]*\).*/\1/p' "$t/m2v.txt")
      if has vdb; then
        t0=$(now); "$sirvdb" vdb2mesh "$t/v.vdb" "$t/v.ply" >/dev/null 2>&1 || true; t1=$(now)
        row vdb "$k" "$(stat -c %s "$t/v.vdb")" "$enc" "$(sub "$t1" "$t0")" "$t/v.ply"
      fi
      if has vdb-half; then
        rm -f "$t/h.vdb" "$t/h.ply"
        t0=$(now); vdb_tool -read "$t/v.vdb" -write codec=blosc bits=16 "$t/h.vdb" >/dev/null 2>&1 || true; t1=$(now)
        if [ -s "$t/h.vdb" ]; then
          t2=$(now); "$sirvdb" vdb2mesh "$t/h.vdb" "$t/h.ply" >/dev/null 2>&1 || true; t1b=$(now)
          row vdb-half "$k" "$(stat -c %s "$t/h.vdb")" "$(add "$enc" "$(sub "$t1" "$t0")")" "$(sub "$t1b" "$t2")" "$t/h.ply"
        fi
      fi
      if has nvdb; then
        rm -f "$t/n.nvdb" "$t/n.vdb" "$t/n.ply"
        tol=$(awk -v v="$vs" -v f="$nvdb_tol" 'BEGIN{printf "%.6g", v * f}')
        t0=$(now); vdb_tool -read "$t/v.vdb" -write codec=blosc bits=N tolerance="$tol" "$t/n.nvdb" >/dev/null 2>&1 || true; t1=$(now)
        if [ -s "$t/n.nvdb" ]; then
          t2=$(now)
          vdb_tool -read "$t/n.nvdb" -write codec=none "$t/n.vdb" >/dev/null 2>&1 && "$sirvdb" vdb2mesh "$t/n.vdb" "$t/n.ply" >/dev/null 2>&1 || true
          t1b=$(now)
          row nvdb "$k" "$(stat -c %s "$t/n.nvdb")" "$(add "$enc" "$(sub "$t1" "$t0")")" "$(sub "$t1b" "$t2")" "$t/n.ply"
        fi
      fi
    done
  fi
  # one eval for every decoded mesh; an unreadable one comes back as {"error": ...}
  local tests=()
  mapfile -t tests < <(cut -f6 "$t/rows" | grep -v '^$' || true)
  : >"$t/e.json"
  if [ ${#tests[@]} -gt 0 ]; then
    "$sirvdb" eval "$m" "${tests[@]}" --samples "$samples" --json >"$t/e.json" 2>"$t/e.err" ||
      sed "s/^/rd.sh: $name: /" "$t/e.err" >&2
  fi
  # metrics per test path, in the order of the TSV columns
  awk -F'\t' -v OFS='\t' -v name="$name" -v cat="$cat" -v faces="$faces" '
    function strip(v) { sub(/,$/, "", v); gsub(/"/, "", v); return v }
    NR == FNR {
      if ($0 ~ /^\{/) { delete f; next }
      if ($0 ~ /^  "/) { k = $0; sub(/^  "/, "", k); sub(/":.*/, "", k); v = $0; sub(/^[^:]*: /, "", v); f[k] = strip(v); next }
      if ($0 ~ /^\}/ && ("test" in f) && !("error" in f))
        got[f["test"]] = f["chamfer_l1"] OFS f["fscore"] OFS f["normal_consistency"] OFS f["hausdorff"] OFS \
                         f["surface_chamfer_l1"] OFS f["surface_fscore"] OFS f["surface_hausdorff"]
      next
    }
    { metrics = ($6 != "" && ($6 in got)) ? got[$6] : "NA\tNA\tNA\tNA\tNA\tNA\tNA"
      print name, cat, faces, $1, $2, $3, $4, $5, metrics }' FS='\n' "$t/e.json" FS='\t' "$t/rows" >>"$tsv"
  rm -rf "$t"
}

total=${#meshes[@]}
start=$(now)
echo "rd.sh: ${total} meshes, codecs: $codecs; models: $models; efforts: $efforts; K: $res; native K: $vdb_res; qp: $qps; jobs $jobs" >&2
i=0
for m in "${meshes[@]}"; do
  i=$((i + 1))
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
  run_mesh "$m" &
  printf '\r[%d/%d] %s (%.0f s)          ' "$i" "$total" "$(basename "$m")" "$(sub "$(now)" "$start")" >&2
done
wait
echo >&2
{ printf "$cols"; for f in "$parts"/*.tsv; do cat "$f"; done; } >"$out"
if [ "$(echo $models | wc -w)" -gt 1 ] || [[ $models == *@*,* ]]; then
  awk -F'\t' -v OFS='\t' 'NR > 1 && $4 ~ /^sirvdb:/ {$5 = substr($4, 8) "@" $5; $4 = "sirvdb:best"; print}' "$out" >"$out.best"
  cat "$out.best" >>"$out"; rm -f "$out.best"
fi
sort -u "$parts/untrained.list" 2>/dev/null >"$out.untrained" || true
rm -rf "$parts"
elapsed=$(sub "$(now)" "$start")
echo "rd.sh: $(($(wc -l <"$out") - 1)) rows in $out, ${elapsed} s wall" >&2
echo "$elapsed" >"$out.seconds"
echo "$jobs" >"$out.jobs"
if [ -n "$bdrate" ]; then
  echo "## Medians per codec and setting"; echo
  "$bdrate" summary "$out"; echo
  echo "## BD-rate, surface Chamfer-L1 (floor-free; ranking)"; echo
  "$bdrate" bd "$out" --metric surface_chamfer_l1; echo
  echo "## BD-rate, paper Chamfer-L1"; echo
  "$bdrate" bd "$out" --metric chamfer_l1
else
  echo "rd.sh: no bdrate binary found (cmake --build BUILD --target bdrate); tables skipped" >&2
fi
