#!/usr/bin/env bash
# Regenerates benchmarks/RESULTS.md and its plots with one command: the full
# rate-distortion run over the test split (benchmarks/rd.sh), the speed table
# (benchmarks/speed.sh, with the kernel checker's GFLOP/s), the BD-rate tables
# (benchmarks/bdrate.c) and the plots (benchmarks/rd_plots.sh, gnuplot).
# usage: benchmarks/results.sh [--build DIR] [--models "default m.snc"] [--quick] [--reuse]
#          [--jobs N] [--reps N] [--strip MESH] [--out FILE.md] [--tsv RD.tsv] [--speed SPEED.md]
#          [--plots DIR]
#   --build DIR  a build folder with sirvdb, benchmarks/bdrate and tests/checkkernels
#                (default build/); the binaries are copied to a temporary folder first so
#                a rebuild during the run cannot change them
#   --models     the models of the sirvdb rows (default: models/*.snc when any ship, else
#                the built-in "default")
#   --quick      rd.sh --quick (4 meshes, few rate points) and 2 speed repetitions
#   --reuse      keep benchmarks/out/rd.tsv and speed.md from the last run; only tables,
#                plots and RESULTS.md are remade (a file RD.tsv.note, when present, is
#                quoted as it is: how that table was made if not by one plain run)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="$root/build"
models=""
quick=0
reuse=0
jobs=$(nproc)
reps=5
strip="$root/../shared/meshes/test/humans__cgal-homer.ply"
md="$root/benchmarks/RESULTS.md"
rdtsv_opt=""
plots="$root/benchmarks"
speedmd=""
while [ $# -gt 0 ]; do
  case $1 in
    --build) build=$2; shift 2 ;;
    --models) models=$2; shift 2 ;;
    --quick) quick=1; shift ;;
    --reuse) reuse=1; shift ;;
    --jobs) jobs=$2; shift 2 ;;
    --reps) reps=$2; shift 2 ;;
    --strip) strip=$2; shift 2 ;;
    --out) md=$2; shift 2 ;;
    --tsv) rdtsv_opt=$2; shift 2 ;;
    --plots) plots=$2; shift 2 ;;
    --speed) speedmd=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "results.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
out="$root/benchmarks/out"
mkdir -p "$out"
bin=$(mktemp -d)
trap 'rm -rf "$bin"' EXIT
for f in sirvdb benchmarks/bdrate tests/checkkernels; do
  if [ ! -x "$build/$f" ]; then
    [ "$f" = tests/checkkernels ] && { echo "results.sh: no $build/$f: no kernel table" >&2; continue; }
    echo "results.sh: $build/$f missing (cmake --build $build --target ${f##*/})" >&2; exit 1
  fi
  mkdir -p "$bin/$(dirname "$f")"; cp "$build/$f" "$bin/$f"
done
ck="$bin/tests/checkkernels"; [ -x "$ck" ] || ck=none
if [ -z "$models" ]; then
  models=$(ls "$root"/models/*.snc 2>/dev/null | tr '\n' ' ' || true)
  [ -n "$models" ] || models=default
fi
S="$bin/sirvdb"; B="$bin/benchmarks/bdrate"
rdtsv=${rdtsv_opt:-$out/rd.tsv}
speedmd=${speedmd:-$out/speed.md}
hirestsv="${rdtsv%.tsv}_hires.tsv"
# the commit the measurements are made at, kept next to them (a --reuse reports the same);
# the files this script writes itself do not count as changes
tree_state() {
  local c d
  c=$(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)
  d=$(git -C "$root" status --porcelain 2>/dev/null |
      grep -v -E ' benchmarks/(RESULTS\.md|[a-z_]+\.png)$' | grep -q . && echo " (with uncommitted changes)" || true)
  echo "\`$c\`$d"
}
if [ $reuse = 0 ]; then
  tree_state >"$rdtsv.commit"
  q=(); [ $quick = 0 ] || { q=(--quick); reps=2; }
  uptime >"$out/load_before.txt"
  bash "$root/benchmarks/rd.sh" "${q[@]}" --jobs "$jobs" --models "$models" --sirvdb "$S" --bdrate "$B" --out "$rdtsv" >"$out/rd.md"
  uptime >"$out/load_after_rd.txt"
  if [ $quick = 0 ] && [ -d "$root/../shared/meshes/hires" ]; then
    # the > 50k-face band: the test split holds one such mesh; the default model, Draco
    bash "$root/benchmarks/rd.sh" --dir "$root/../shared/meshes/hires" --jobs "$jobs" --models default \
      --codecs "sirvdb draco" --qp "6 7 8 9 10 11 12 13 14" --sirvdb "$S" --bdrate "$B" --out "$hirestsv" >"$out/rd_hires.md"
  fi
  bash "$root/benchmarks/speed.sh" --reps "$reps" --sirvdb "$S" --checkkernels "$ck" >"$speedmd"
fi
bash "$root/benchmarks/rd_plots.sh" --tsv "$rdtsv" --outdir "$plots" --bdrate "$B" --sirvdb "$S" --strip "$strip" \
  --model default

# ---- RESULTS.md ----
measured_at=$(cat "$rdtsv.commit" 2>/dev/null || echo "unknown")
cpu=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
cores=$(nproc)
meshes=$(tail -n +2 "$rdtsv" | cut -f1 | sort -u | wc -l)
secs=$(cat "$rdtsv.seconds" 2>/dev/null || echo "?")
[ ! -f "$rdtsv.jobs" ] || jobs=$(cat "$rdtsv.jobs")
mins=$(awk -v s="$secs" 'BEGIN{printf "%.1f", s / 60}')
med_col() { # codec setting column-number -> median
  awk -F'\t' -v c="$1" -v s="$2" -v k="$3" 'NR > 1 && $4 == c && $5 == s && $k != "NA" {print $k}' "$rdtsv" | sort -g |
    awk '{a[NR]=$1} END{if (NR == 0) print "nan"; else print (NR%2)?a[(NR+1)/2]:(a[NR/2]+a[NR/2+1])/2}'
}
mb() { printf '%.0f' "$(med_col "$1" "$2" 6)"; }    # median bytes
md_() { printf '%.3g' "$(med_col "$1" "$2" 13)"; }  # median surface Chamfer-L1
# the sirvdb codec of the table with the most rows (the main curve of the tables below)
sirlabel=$(awk -F'\t' 'NR > 1 && $4 ~ /^sirvdb/ {print $4}' "$rdtsv" | sort | uniq -c | sort -rn | awk 'NR == 1 {print $2}')
! grep -q $'\tsirvdb:best\t' "$rdtsv" || sirlabel="sirvdb:best"
[ -n "$sirlabel" ] || sirlabel="sirvdb:default"
sirlabels=$(awk -F'\t' 'NR > 1 && $4 ~ /^sirvdb/ {print $4}' "$rdtsv" | sort -u | tr '\n' ' ')
# the default model's rows: by its name (compress --help names it), else sirvdb:default
deflabel="sirvdb:$("$S" compress --help | sed -n 's/.*; default: \([A-Za-z0-9_.-]*\).*/\1/p' | head -1)"
grep -q $'\t'"$deflabel"$'\t' "$rdtsv" || deflabel="sirvdb:default"
untrained=0   # rd.sh lists in RD.tsv.untrained the labels whose compress said "untrained placeholder"
! grep -qx "$sirlabel" "$rdtsv.untrained" 2>/dev/null || untrained=1
bd_sd=$("$B" bd "$rdtsv" --metric surface_chamfer_l1)
computable=$(echo "$bd_sd" | sed -n "s/^- $sirlabel vs draco: \([0-9]*\) meshes computable.*/\1/p")
# bdcell TEXT LABEL ROW PEER: one cell ("median / mean (n)") of the BD table "LABEL vs" in TEXT
bdcell() {
  echo "$1" | awk -F' [|] ' -v l="| $2 vs" -v r="$3" -v p="$4:" '
    index($0, l) == 1 { t = 1; c = 0; for (i = 2; i <= NF; i++) if (index($i, p) == 1) c = i; next }
    t && /^$/ { t = 0 }
    t && c && ($1 == "| " r || $1 == "| **" r "**") { sub(/ [|]$/, "", $c); print $c; found = 1; exit }
    END { if (!found) print "- (no meshes)" }'
}
{
  echo "# Benchmarks: sirvdb against its peers"
  echo
  echo "Generated by \`bash benchmarks/results.sh\` on $(date -u +%Y-%m-%d) (UTC), commit $measured_at,"
  echo "on $cpu, $cores cores. Load: before the run \`$(sed "s/.*load average/load average/" "$out/load_before.txt" 2>/dev/null)\`,"
  echo "after the RD run \`$(sed "s/.*load average/load average/" "$out/load_after_rd.txt" 2>/dev/null)\` (absolute times depend on that"
  echo "load on a shared machine; the speed ratios are measured in the same run and are the"
  echo "numbers to read)."
  echo
  if [ $untrained = 1 ]; then
    echo "> **The sirvdb rows come from an untrained model.** The built-in model (\`default\`,"
    echo "> \`random-1\`) is a randomly initialised placeholder until trained models ship in"
    echo "> \`models/*.snc\`; its decoded surfaces are noise and its files are large. Every sirvdb"
    echo "> number below (bytes, distortion, BD-rate) says nothing about the method yet; the"
    echo "> peer numbers, the speed of every stage and the benchmark machinery are real. Rerun"
    echo "> \`bash benchmarks/results.sh\` once a model ships (it picks up \`models/*.snc\`)."
    echo
  fi
  echo "Reproduce: \`bash benchmarks/results.sh\` (everything: the RD run took ${mins} min here, the speed run a few),"
  echo "\`bash benchmarks/rd.sh [--quick]\` (the RD table alone), \`bash benchmarks/speed.sh\`"
  echo "(the speed table alone), \`bash benchmarks/results.sh --reuse\` (tables and plots from the last run)."
  echo "The rows below are effort 0 (one feed-forward pass); encoder effort 3-9 (latent refinement) and"
  echo "rate control (\`--size\`, \`--error\`) are measured in \`benchmarks/EFFORT.md\`"
  echo "(\`rd.sh --efforts\`, \`benchmarks/ratecontrol.sh\`): they take too long for this run."
  echo
  echo "## Rate-distortion"
  echo
  echo "$meshes meshes of \`../shared/meshes/test\`; the whole RD run took ${mins} min wall"
  echo "($(tail -n +2 "$rdtsv" | wc -l) rows, $jobs meshes in parallel). Rates are bytes of the whole"
  echo "compressed file; distortion is \`sirvdb eval\` of the decoded mesh against the original"
  echo "(100,000 samples): the paper protocol (Chamfer-L1, F-score at 0.005, normal consistency)"
  echo "and the floor-free surface protocol (Chamfer-L1, F-score, Hausdorff). Codecs:"
  echo
  echo "| codec | settings | what |"
  echo "|---|---|---|"
  for l in $sirlabels; do
    [ "$l" != sirvdb:best ] || continue
    echo "| \`$l\` | K = $(awk -F'\t' -v c="$l" 'NR>1 && $4==c {print $5}' "$rdtsv" | sort -un | tr '\n' ' ') | \`sirvdb compress --res K --model ${l#sirvdb:}\`, \`sirvdb decompress\` to a mesh |"
  done
  case " $sirlabels " in *" sirvdb:best "*)
    echo "| \`sirvdb:best\` | all of the above | every model's points together (the best model and K for each size): the curve of the BD-rate tables |" ;;
  esac
  echo "| \`draco\` | qp = $(awk -F'\t' 'NR>1 && $4=="draco" {print $5}' "$rdtsv" | sort -un | tr '\n' ' ') | \`draco_encoder -qp Q -cl 10\`, \`draco_decoder\` (Debian draco 1.5.5) |"
  echo "| \`vdb\` | K = $(awk -F'\t' 'NR>1 && $4=="vdb" {print $5}' "$rdtsv" | sort -un | tr '\n' ' ') | our narrow band (\`sirvdb mesh2vdb --res K\`) as OpenVDB writes it by default (32-bit floats, blosc), decoded by \`sirvdb vdb2mesh\` |"
  echo "| \`vdb-half\` | same K | the same grid rewritten by \`vdb_tool -write codec=blosc bits=16\` (16-bit floats) |"
  echo "| \`nvdb\` | same K | the same grid as NanoVDB with adaptive bit width, \`vdb_tool -write codec=blosc bits=N tolerance=0.1 voxel\`, read back by \`vdb_tool\` |"
  echo
  if [ -s "$rdtsv.note" ]; then cat "$rdtsv.note"; echo; fi
  echo "Encode and decode seconds are the wall time of the commands (mesh file to compressed"
  echo "file to mesh file; for the native VDB rows encode includes \`mesh2vdb\`), with $jobs meshes"
  echo "running at once on a loaded machine: see the speed section for clean ratios."
  echo "K = 384 and 512 are not in the default grid: they would take about 4x the run time"
  echo "(the network's work grows with K^2); \`rd.sh --res \"64 96 128 192 256 384 512\" --vdb-res \"128 256 512\"\`"
  echo "runs them, and \`models/validation.md\` has every model at K = 384 on the validation split."
  echo
  echo "### Medians over all meshes per codec and setting"
  echo
  "$B" summary "$rdtsv"
  echo
  echo "(\`floor\`: each mesh evaluated against itself: the paper protocol's sampling floor;"
  echo "the surface protocol scores 0 there.)"
  echo
  echo "![RD curves per category](rd_categories.png)"
  echo
  echo "![RD curves, paper protocol](rd_paper.png)"
  echo
  echo "![RD curves of single meshes](rd_meshes.png)"
  echo
  echo "![decoded meshes](strip.png)"
  echo
  echo "(The strip: $(basename "$strip") decoded by sirvdb with the default model at three K, above Draco at the"
  echo "nearest sizes, no setting twice; Draco's decoded mesh is made a level set by \`sirvdb mesh2vdb --res 512\`"
  echo "so that both rows are rendered alike by \`vdb_tool -render\`.)"
  echo
  echo "### BD-rate"
  echo
  echo "Bjontegaard delta rate, computed by \`benchmarks/bdrate.c\` per mesh: each curve is the"
  echo "codec's points on that mesh after dropping dominated ones; ln(bytes) is interpolated as a"
  echo "function of log10(Chamfer-L1) by monotone piecewise cubic Hermite interpolation (PCHIP,"
  echo "Fritsch-Carlson: the piecewise-cubic variant of VCEG-AI11, no overshoot, any number of"
  echo "points >= 2), both curves are averaged over the overlap of their distortion ranges and"
  echo "BD-rate = exp(mean difference) - 1 (\`bdrate bd --fit cubic\` gives the classic VCEG-M33"
  echo "least-squares cubic instead). Negative: the first codec needs fewer bytes at equal"
  echo "distortion. A mesh whose curves do not overlap is \"not computable\" and left out of the"
  echo "medians and means. Tested on synthetic curves (\`ctest -R test_bdrate\`: half the rate"
  echo "gives -50.0%, identical curves 0%, no overlap not computable)."
  echo
  echo "#### $sirlabel against each peer, surface Chamfer-L1 (floor-free; the ranking)"
  echo
  echo "$bd_sd"
  echo
  echo "<details><summary>per mesh (surface Chamfer-L1)</summary>"
  echo
  "$B" bd "$rdtsv" --metric surface_chamfer_l1 --per-mesh | sed -n '/^| mesh | category/,$p'
  echo "</details>"
  echo
  echo "#### $sirlabel against each peer, paper-protocol Chamfer-L1"
  echo
  echo "Pairs whose whole overlap lies within 10% of the mesh's sampling floor (the paper"
  echo "protocol's Chamfer-L1 of the mesh against itself) are flagged and left out."
  echo
  "$B" bd "$rdtsv" --metric chamfer_l1
  echo
  echo "#### The peers against each other (surface Chamfer-L1)"
  echo
  echo "The same computation between the peers, where the curves do overlap: a check of the"
  echo "method on real curves, and the trade-offs among the peers themselves."
  echo
  "$B" bd "$rdtsv" --metric surface_chamfer_l1 --test draco | sed '/^BD-rate (/d'
  "$B" bd "$rdtsv" --metric surface_chamfer_l1 --test nvdb | sed '/^BD-rate (/d'
  "$B" bd "$rdtsv" --metric surface_chamfer_l1 --test vdb-half | sed '/^BD-rate (/d'
  echo
  if [ -s "$hirestsv" ]; then
    hmeshes=$(tail -n +2 "$hirestsv" | cut -f1 | sort -u | wc -l)
    hsecs=$(cat "$hirestsv.seconds" 2>/dev/null || echo "?")
    hlabel=$(awk -F'\t' 'NR > 1 && $4 ~ /^sirvdb/ {print $4; exit}' "$hirestsv")
    echo "## High-poly meshes"
    echo
    hf=$(tail -n +2 "$hirestsv" | awk -F'\t' '!s[$1]++ {print $3}' | sort -n)
    hrange="$(echo "$hf" | head -1 | awk '{printf "%.0fk", $1 / 1000}') to $(echo "$hf" | tail -1 | awk '{printf "%.0fk", $1 / 1000}')"
    echo "$hmeshes meshes of \`../shared/meshes/hires\` ($hrange faces, $(echo "$hf" | awk '$1 > 50000' | wc -l) of them in the > 50k band, which the"
    echo "test split barely has), \`$hlabel\` at K = $(awk -F'\t' -v c="$hlabel" 'NR>1 && $4==c {print $5}' "$hirestsv" | sort -un | tr '\n' ' ')against Draco qp 6..14,"
    echo "in $(awk -v s="$hsecs" 'BEGIN{printf "%.1f", s / 60}') min (\`rd.sh --dir ../shared/meshes/hires --models default --codecs \"sirvdb draco\"\`)."
    echo "Draco spends bytes per vertex, sirvdb per unit of area, so this is where the curves move."
    echo
    "$B" summary "$hirestsv"
    echo
    "$B" bd "$hirestsv" --metric surface_chamfer_l1
    echo
    echo "<details><summary>per mesh (surface Chamfer-L1)</summary>"
    echo
    "$B" bd "$hirestsv" --metric surface_chamfer_l1 --per-mesh | sed -n '/^| mesh | category/,$p'
    echo "</details>"
    echo
  fi
  echo "## Speed"
  echo
  echo "\`bash benchmarks/speed.sh\`: K = 256, Draco at qp 11, three test meshes of different"
  echo "sizes, every tool run in turn in the same loop, median of the repetitions."
  echo
  cat "$speedmd"
  echo
  echo "## Where sirvdb loses"
  echo
  if [ $untrained = 1 ]; then
    echo "- **Everywhere on rate-distortion, today**, because the model is untrained: at K = 256 its"
    echo "  median file is $(mb "$sirlabel" 256) bytes at a surface Chamfer-L1 of $(md_ "$sirlabel" 256), while Draco at qp 11"
    echo "  needs $(mb draco 11) bytes for $(md_ draco 11) and the native VDB at K = 256 $(mb vdb 256) bytes"
    echo "  (16-bit: $(mb vdb-half 256), NanoVDB: $(mb nvdb 256)) for $(md_ vdb 256)."
    echo "  Against Draco the curves overlap on ${computable:-0} of $meshes meshes, so the BD-rate is not computable"
    echo "  for the rest: sirvdb's whole curve lies at higher distortion than Draco's coarsest setting."
  fi
  if [ $untrained = 0 ]; then
    echo "- **On rate-distortion against Draco, today**: BD-rate of \`$sirlabel\` against Draco on the"
    echo "  surface Chamfer-L1 is $(bdcell "$bd_sd" "$sirlabel" all draco) (median / mean over the meshes whose"
    echo "  curves overlap, n), against the paper's aim of -30% or better. By band: < 5k faces"
    echo "  $(bdcell "$bd_sd" "$sirlabel" "band < 5k faces" draco), 5k-50k $(bdcell "$bd_sd" "$sirlabel" "band 5k-50k faces" draco)."
    if [ "$deflabel" != "$sirlabel" ]; then
      echo "  The default model \`$deflabel\` alone: $(bdcell "$bd_sd" "$deflabel" all draco) (< 5k faces"
      echo "  $(bdcell "$bd_sd" "$deflabel" "band < 5k faces" draco), 5k-50k $(bdcell "$bd_sd" "$deflabel" "band 5k-50k faces" draco));"
      echo "  it can beat \`$sirlabel\`: that curve joins every model's undominated points, which"
      echo "  interpolate above the best model's own curve where the models alternate, and its wider"
      echo "  range takes in the high-quality end where Draco is cheapest."
    fi
    echo "  At K = 256 the median file of \`$deflabel\` (the default model) is $(mb "$deflabel" 256) bytes at a surface"
    echo "  Chamfer-L1 of $(md_ "$deflabel" 256); Draco at qp 11 needs $(mb draco 11) bytes for $(md_ draco 11). The models"
    echo "  were trained for CPU-hours (how long: models/README.md), the paper's for a GPU-day."
  fi
  echo "- **Against Draco on small meshes, by construction**: Draco's rate grows with the vertex"
  echo "  count (median $(mb draco 11) bytes at qp 11 here), sirvdb's with the surface area at a given K"
  echo "  (its latents cover the whole narrow band); low-poly CAD and game meshes are where the"
  echo "  paper's method has the least room."
  echo "- **Speed**: encoding runs a 430K-parameter network over every voxel of the band and"
  echo "  decoding runs it again plus marching cubes; Draco's encoder and decoder take"
  echo "  milliseconds (see the ratios above). mesh2vdb and vdb2mesh against vdb_tool: see the table."
  echo "- The native VDB rows are lossless up to the grid and need no model; their files are"
  echo "  large but they are the reference any trained sirvdb model must beat on bytes at the"
  echo "  same K."
} >"$md"
echo "results.sh: wrote $md" >&2
