#!/usr/bin/env bash
# Peers side by side, in the same run: blort (default configuration), ViSP vpMbGenericTracker
# (EDGE, KLT, EDGE+KLT via blort_visp_peer) and OpenCV contrib rapid (RAPID, OLS, GOS via
# blort_rapid_peer) on the same frames:
#   - the real ViSP cube sequence (no ground truth: deviation from ViSP EDGE+KLT and from blort
#     as the mean distance of the 8 projected cube corners, px), and
#   - generated sequences with ground truth (box 9x6x4 cm and cylinder r 3.5 x 10 cm at 0.35 m
#     and 0.5 m, regular variant): success at 5 cm / 5 deg and median errors, pooled over all.
# Every tracker starts from the same initial pose (frame 0 ground truth / cube.0.pos) and gets
# nothing else. ms/frame is the tracking call only (decoding excluded): blort's own
# "ms/frame tracking" (Tracker::track), the peers' per-frame `ms` column (track() / compute()).
#
# usage: benchmarks/peers.sh BUILD_DIR OUT_DIR
#   env: PEERS_FRAMES (frames per generated sequence) [120]
#        PEERS_SEQS (space-separated subset of the generated sequences, SHAPE_dDIST)
# Writes OUT_DIR/peers.md, OUT_DIR/peers.csv, the per-tracker pose CSVs and logs.
set -euo pipefail

if [[ $# -ne 2 ]]; then
  echo "usage: $0 BUILD_DIR OUT_DIR" >&2
  exit 2
fi
BUILD=$(cd "$1" && pwd)
mkdir -p "$2"
OUT=$(cd "$2" && pwd)
FRAMES=${PEERS_FRAMES:-120}
VISP_DATA=/usr/share/visp-images-data/ViSP-images/mbt

find_bin() {  # first existing executable named $1 under the build dir's usual places
  local p
  for p in "$BUILD/$1" "$BUILD/blort/cli/$1" "$BUILD/benchmarks/$1" "$BUILD/bin/$1"; do
    [[ -f $p && -x $p ]] && { echo "$p"; return 0; }
  done
  return 1
}
BLORT=$(find_bin blort) || { echo "peers.sh: no blort binary in $BUILD (make blort_cli)" >&2; exit 1; }
COMPARE=$(find_bin blort_compare_poses) || { echo "peers.sh: build blort_compare_poses" >&2; exit 1; }
PREP=$(find_bin blort_peer_prep) || { echo "peers.sh: build blort_peer_prep" >&2; exit 1; }
SKIPPED=()
skip() { SKIPPED+=("$1"); echo "peers.sh: skip $1"; }
VISP=$(find_bin blort_visp_peer) || { VISP=""; skip "ViSP peers: blort_visp_peer not built (needs libvisp-dev)"; }
RAPID=$(find_bin blort_rapid_peer) || { RAPID=""; skip "OpenCV rapid peers: blort_rapid_peer not built (needs libopencv-contrib-dev)"; }
if [[ ! -f $VISP_DATA/cube/image0000.pgm ]]; then
  skip "the cube sequence: $VISP_DATA/cube not found (install visp-images-data)"
  CUBE=0
else
  CUBE=1
fi

TRACKERS=(blort)
[[ -n $VISP ]] && TRACKERS+=(visp-edge visp-klt visp-edge+klt)
[[ -n $RAPID ]] && TRACKERS+=(rapid ols gos)

fmt_ratio() {  # fmt_ratio BLORT_MS MS -> fps ratio MS's tracker / blort ("-" when unknown)
  awk -v b="$1" -v m="$2" 'BEGIN{if (b == "" || m == "" || m == 0) print "-"; else printf "%.2f", b / m}'
}

kv() {  # kv KEY "k=v k=v ..." -> value of KEY (empty when absent)
  sed -n "s/.*\b$1=\([^ ]*\).*/\1/p" <<<"$2"
}

# run_tracker NAME SEQDIR IMAGES MODEL CAMERA_ARGS... writes $SEQDIR/NAME.csv; prints ms/frame.
# Extra inputs through globals: BLORT_INIT (blort's init args), POS (.pos), INIT_CSV (.csv),
# CAO (ViSP model), VISP_XML (ViSP config).
run_tracker() {
  local name=$1 dir=$2 images=$3 model=$4 camera=$5 csv="$2/$1.csv" log="$2/$1.log" line ms
  rm -f "$csv"
  case $name in
    blort)
      "$BLORT" track --model "$model" --camera "$camera" --video "$images" "${BLORT_INIT[@]}" \
        --out "$csv" >"$log" 2>&1 || echo "peers.sh: blort failed on $dir (see $log)" >&2
      ms=$(sed -n 's/.*(\([0-9.]*\) ms\/frame tracking).*/\1/p' "$log")
      ;;
    visp-*)
      "$VISP" --mode "${name#visp-}" --images "$images" --model "$CAO" --config "$VISP_XML" \
        --init-pos "$POS" --out "$csv" >"$log" 2>&1 ||
        echo "peers.sh: $name stopped early on $dir: $(tail -1 "$log")" >&2
      ms=""
      ;;
    rapid | ols | gos)
      local init=(--init-csv "$INIT_CSV")
      [[ -z $INIT_CSV ]] && init=(--init-pos "$POS")
      local cam=(--camera "$camera")
      [[ $camera == *.xml ]] && cam=(--visp-xml "$camera")
      "$RAPID" --method "$name" --images "$images" --model "$model" "${cam[@]}" "${init[@]}" \
        --out "$csv" >"$log" 2>&1 || echo "peers.sh: $name failed on $dir: $(tail -1 "$log")" >&2
      ms=""
      ;;
  esac
  echo "${ms}"
}

CSV=$OUT/peers.csv
echo "sequence,tracker,frames,ms_per_frame,fps,fps_ratio_to_blort,success_5cm_5deg,median_t_mm,median_r_deg,corner_px_vs_visp_edge_klt,corner_px_vs_blort" >"$CSV"
START=$(date +%s)

# ---------------- generated sequences with ground truth ----------------
SEQS=(${PEERS_SEQS:-box_d0.35 box_d0.50 cylinder_d0.35 cylinder_d0.50})
POOL=$OUT/pooled
mkdir -p "$POOL"
declare -A MS_SUM=() MS_N=()
for t in "${TRACKERS[@]}"; do MS_SUM[$t]=0; MS_N[$t]=0; done
seed=10
for seq in "${SEQS[@]}"; do
  seed=$((seed + 1))
  shape=${seq%_d*}
  dist=${seq#*_d}
  dir=$OUT/$seq
  mkdir -p "$dir"
  echo "peers.sh: generating $seq ($FRAMES frames)"
  tex_seed=1
  [[ $shape == cylinder ]] && tex_seed=3
  "$PREP" model --shape "$shape" --seed "$tex_seed" --obj "$dir/shape.obj" --cao "$dir/model.cao"
  "$BLORT" generate --out "$dir" --model "$dir/shape.obj" --frames "$FRAMES" --distance "$dist" \
    --seed "$seed" --variant regular >"$dir/generate.log" 2>&1 ||
    { echo "peers.sh: blort generate failed: $(tail -1 "$dir/generate.log")" >&2; exit 1; }
  "$PREP" visp-config --camera "$dir/camera.yaml" --out "$dir/visp.xml"
  "$PREP" pos --csv "$dir/groundtruth.csv" --out "$dir/init.pos"
  POS=$dir/init.pos INIT_CSV=$dir/groundtruth.csv CAO=$dir/model.cao VISP_XML=$dir/visp.xml
  BLORT_INIT=(--init "$dir/groundtruth.csv")
  seq_blort_ms=""
  for t in "${TRACKERS[@]}"; do
    echo "peers.sh:   $seq: $t"
    ms=$(run_tracker "$t" "$dir" "$dir/frames/%04d.png" "$dir/model.obj" "$dir/camera.yaml")
    [[ -f $dir/$t.csv ]] || continue
    line=$("$COMPARE" --est "$dir/$t.csv" --gt "$dir/groundtruth.csv")
    [[ -z $ms ]] && ms=$(kv mean_ms "$line")
    [[ $t == blort ]] && seq_blort_ms=$ms
    n=$(kv frames "$line")
    MS_SUM[$t]=$(awk -v a="${MS_SUM[$t]}" -v m="$ms" -v n="$n" 'BEGIN{print a + m * n}')
    MS_N[$t]=$((MS_N[$t] + n))
    echo "$seq,$t,$n,$ms,$(awk -v m="$ms" 'BEGIN{printf "%.1f", 1000/m}'),$(fmt_ratio "$seq_blort_ms" "$ms"),$(kv success "$line"),$(kv median_t_mm "$line"),$(kv median_r_deg "$line"),," >>"$CSV"
  done
done

# Pool all generated sequences into one CSV per tracker (frame ids offset per sequence) so the
# success rate and medians are over all frames, not averages of per-sequence numbers.
pool() {  # pool FILE_NAME -> $POOL/FILE_NAME with frames k*100000+f
  local k=0 first=1 f
  for seq in "${SEQS[@]}"; do
    f=$OUT/$seq/$1
    if [[ -f $f ]]; then
      awk -F, -v off=$((k * 100000)) -v hdr=$first 'NR==1{if(hdr)print; next}{$1=$1+off; print}' OFS=, "$f"
      first=0
    fi
    k=$((k + 1))
  done >"$POOL/$1"
}
pool groundtruth.csv
for t in "${TRACKERS[@]}"; do pool "$t.csv"; done

# ---------------- the real ViSP cube sequence ----------------
if [[ $CUBE == 1 ]]; then
  dir=$OUT/cube
  mkdir -p "$dir"
  POS=$VISP_DATA/cube.0.pos INIT_CSV="" CAO=$VISP_DATA/cube.cao VISP_XML=$VISP_DATA/cube.xml
  BLORT_INIT=(--init-visp "$POS")
  declare -A CUBE_MS=()
  for t in "${TRACKERS[@]}"; do
    echo "peers.sh:   cube: $t"
    CUBE_MS[$t]=$(run_tracker "$t" "$dir" "$VISP_DATA/cube/image%04d.pgm" "$VISP_DATA/cube.cao" "$VISP_DATA/cube.xml")
  done
fi

# ---------------- tables ----------------
MD=$OUT/peers.md
{
  echo "# Peers side by side"
  echo
  echo "Machine: $(nproc) cores, $(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1); $(date -u +%Y-%m-%d)."
  echo "Source: $(git -C "$(dirname "$0")" rev-parse --short HEAD 2>/dev/null || echo unknown)$(git -C "$(dirname "$0")" diff --quiet HEAD 2>/dev/null || echo ' + uncommitted changes')."
  echo "blort: default configuration (\`blort track\`, no --config). ms/frame = tracking call only"
  echo "(decoding excluded): blort's Tracker::track, ViSP's vpMbGenericTracker::track,"
  echo "cv::rapid::Tracker::compute (100 lines, radius 20 px, <= 5 iterations). fps = 1000 / (ms/frame);"
  echo "ratio = tracker fps / blort fps."
  for line in "${SKIPPED[@]}"; do echo; echo "Skipped: $line."; done
  echo
  echo "## Generated sequences with ground truth"
  echo
  echo "${#SEQS[@]} sequences x $FRAMES frames (${SEQS[*]}; regular variant, 640x480),"
  echo "pooled: success = fraction of all frames within 5 cm and 5 deg (frames after a tracker stops"
  echo "count as failures), medians over all frames. Rotation error is the full 3D angle: edge- and"
  echo "silhouette-only trackers (ViSP EDGE, RAPID/OLS/GOS) cannot observe a cylinder's spin about"
  echo "its axis, which counts against them on the cylinder sequences. ViSP gets the same geometry as"
  echo ".cao (box polygons; analytic cylinder + cap circles) and blort_peer_prep's XML settings."
  echo
  echo "| tracker | ms/frame | fps | fps ratio to blort | success 5cm/5deg | median t (mm) | median r (deg) |"
  echo "|---|---:|---:|---:|---:|---:|---:|"
} >"$MD"
blort_ms=""
[[ ${MS_N[blort]:-0} -gt 0 ]] && blort_ms=$(awk -v s="${MS_SUM[blort]}" -v n="${MS_N[blort]}" 'BEGIN{print s / n}')
for t in "${TRACKERS[@]}"; do
  [[ ${MS_N[$t]:-0} -gt 0 && -s $POOL/$t.csv ]] || { echo "| $t | (no output) | | | | | |" >>"$MD"; continue; }
  ms=$(awk -v s="${MS_SUM[$t]}" -v n="${MS_N[$t]}" 'BEGIN{printf "%.2f", s / n}')
  line=$("$COMPARE" --est "$POOL/$t.csv" --gt "$POOL/groundtruth.csv")
  ratio=$(fmt_ratio "$blort_ms" "$ms")
  fps=$(awk -v m="$ms" 'BEGIN{printf "%.1f", 1000/m}')
  succ=$(awk -v s="$(kv success "$line")" 'BEGIN{printf "%.1f %%", 100*s}')
  echo "| $t | $ms | $fps | $ratio | $succ | $(kv median_t_mm "$line") | $(kv median_r_deg "$line") |" >>"$MD"
  echo "generated_pooled,$t,$(kv frames "$line"),$ms,$fps,$ratio,$(kv success "$line"),$(kv median_t_mm "$line"),$(kv median_r_deg "$line"),," >>"$CSV"
done
{
  echo
  echo "Per sequence (success 5cm/5deg, median t mm; inf: the tracker stopped before half the frames):"
  echo
  printf "| tracker |"; for s in "${SEQS[@]}"; do printf " %s |" "$s"; done; echo
  printf "|---|"; for s in "${SEQS[@]}"; do printf -- "---:|"; done; echo
  for t in "${TRACKERS[@]}"; do
    printf "| %s |" "$t"
    for s in "${SEQS[@]}"; do
      awk -F, -v s="$s" -v t="$t" '$1==s && $2==t {printf " %.0f %% / %s |", 100*$7, $8; found=1} END{if(!found) printf " - |"}' "$CSV"
    done
    echo
  done
} >>"$MD"

if [[ $CUBE == 1 ]]; then
  dir=$OUT/cube
  {
    echo
    echo "## Real ViSP cube sequence (218 frames, 640x480, no ground truth)"
    echo
    echo "Deviation = mean over frames of the mean distance (px) between the 8 cube corners projected"
    echo "with this tracker's pose and with the reference's (frames both have)."
    echo
    echo "| tracker | ms/frame | fps | fps ratio to blort | corner px vs ViSP EDGE+KLT | corner px vs blort | frames |"
    echo "|---|---:|---:|---:|---:|---:|---:|"
  } >>"$MD"
  cube_blort_ms=${CUBE_MS[blort]:-}
  for t in "${TRACKERS[@]}"; do
    [[ -s $dir/$t.csv ]] || { echo "| $t | (no output) | | | | | |" >>"$MD"; continue; }
    ms=${CUBE_MS[$t]}
    if [[ -z $ms ]]; then
      ref=$dir/blort.csv
      [[ -s $ref ]] || ref=$dir/$t.csv
      ms=$(kv mean_ms "$("$COMPARE" --est "$dir/$t.csv" --ref "$ref" --model "$CAO" --visp-xml "$VISP_XML")")
    fi
    dev() {  # corner deviation of $t against tracker $1's CSV, "-" if that one is missing
      [[ -s $dir/$1.csv ]] || { echo "-"; return; }
      kv corner_px "$("$COMPARE" --est "$dir/$t.csv" --ref "$dir/$1.csv" --model "$CAO" --visp-xml "$VISP_XML")"
    }
    vs_visp=$(dev visp-edge+klt)
    vs_blort=$(dev blort)
    n=$(($(wc -l <"$dir/$t.csv") - 1))
    fps=$(awk -v m="$ms" 'BEGIN{printf "%.1f", 1000/m}')
    ratio=$(fmt_ratio "$cube_blort_ms" "$ms")
    echo "| $t | $(awk -v m="$ms" 'BEGIN{printf "%.2f", m}') | $fps | $ratio | $vs_visp | $vs_blort | $n |" >>"$MD"
    echo "cube,$t,$n,$ms,$fps,$ratio,,,,$vs_visp,$vs_blort" >>"$CSV"
  done
  {
    echo
    echo "The cube frames are greyscale: OLS and GOS score search-line segments by hue-saturation"
    echo "histograms of coloured pixels only, so they have no appearance cue here (OLS finds no"
    echo "correspondences and keeps the initial pose; GOS falls back to its edge-path term)."
  } >>"$MD"
fi
echo >>"$MD"
echo "Total wall time of this run: $(($(date +%s) - START)) s." >>"$MD"
cat "$MD"
echo "peers.sh: wrote $MD and $CSV"
