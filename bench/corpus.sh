#!/bin/sh
# corpus.sh -- the experiment of the paper's section 5.1 on a folder of surface meshes.
#
#   sh bench/corpus.sh HEXBL [DIR] [-- EXTRA_OPTIONS...]    (make bench-corpus DIR=... ARGS=...)
#
# For every mesh of DIR (default ../shared/corpus; *.msh *.obj *.off *.mesh *.vtk, and *.gz
# through gzip -dc), runs `hexbl IN -o OUT --report R.json` (the solved valences) and
# `hexbl IN --extrude ...` (the all-2 extrusion through the same geometry), one table row per
# mesh (tab-separated, on stdout), then a summary in the form of section 5.1: topologically
# valid layers, energy reduction against the extrusion (Eq. 4), min SICN better than the
# extrusion's, mean of the per-model min and mean SICN, models with inverted hexes, time per
# 10k hexes, then the geometry budget, the degradation and the poor elements (min SICN of
# the wall quads Q_s, hexes with SICN < 0.2, vertices thinned and simplified, places left
# inverted, whole-run wall time), overlapping quad pairs and inner nodes outside the volume.
# HBL_CORPUS_HEXCHECK="python3 ../shared/tools/hexcheck.py" also runs that independent checker
# with --require-positive on every solved layer (column hexcheck, PASS or FAIL). Each run is limited to HBL_CORPUS_TIMEOUT seconds (default 900) when `timeout`
# exists; a run that fails or times out counts as not valid. HBL_CORPUS_JOBS=N runs N meshes
# at a time (default 1; times are wall times of each run, so only use N <= free cores). Only POSIX sh, awk and the
# binary are needed (gzip for .gz inputs). Writes only into a temporary folder.
HEXBL=${1:?usage: sh bench/corpus.sh HEXBL [DIR] [-- OPTIONS]}
shift
DIR=../shared/corpus
if [ $# -gt 0 ] && [ "$1" != "--" ]; then DIR=$1; shift; fi
[ "${1:-}" = "--" ] && shift
if [ ! -d "$DIR" ]; then
  echo "corpus: $DIR not found, experiment skipped" >&2
  exit 0
fi
TMO=${HBL_CORPUS_TIMEOUT:-900}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/hexbl-corpus-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
trap 'exit 130' INT TERM
run_limited() {
  if command -v timeout > /dev/null 2>&1; then timeout "$TMO" "$@"; else "$@"; fi
}
# value of "key" in the report's flat "summary" object (its first occurrence)
key() {
  sed -n "s/^[[:space:]]*\"$2\":[[:space:]]*\\([^,]*\\),\\{0,1\\}[[:space:]]*\$/\\1/p" "$1" 2>/dev/null |
    head -n 1 | tr -d '"'
}
ls "$DIR" | LC_ALL=C sort > "$tmp/files"
JOBS=${HBL_CORPUS_JOBS:-1}
# one mesh: both runs, one row (index first, for the ordering of parallel workers)
run_mesh() { # index file workdir
  i=$1; f=$2; w=$3
  shift 3
  case "$f" in
    *.msh.gz|*.obj.gz|*.off.gz|*.mesh.gz|*.vtk.gz)
      command -v gzip > /dev/null 2>&1 || { echo "corpus: no gzip, $f skipped" >&2; return; }
      base=${f%.gz}; in="$w/in.${base##*.}"
      gzip -dc "$DIR/$f" > "$in" || return ;;
    *.msh|*.obj|*.off|*.mesh|*.vtk) in="$w/in.${f##*.}"; cp "$DIR/$f" "$in" ;;
    *) return ;;
  esac
  rm -f "$w/s.json" "$w/e.json" "$w/out.msh" "$w/ext.msh"
  run_limited "$HEXBL" "$in" -o "$w/out.msh" --report "$w/s.json" --no-compare -q "$@" \
    2> "$w/s.err"
  rs=$?
  run_limited "$HEXBL" "$in" -o "$w/ext.msh" --extrude --report "$w/e.json" --no-compare -q "$@" \
    2> "$w/e.err"
  re=$?
  hc=
  if [ -n "${HBL_CORPUS_HEXCHECK:-}" ]; then
    # the independent checker on the solved layer; PASS needs positive Jacobians everywhere
    if [ -s "$w/out.msh" ] && $HBL_CORPUS_HEXCHECK "$in" "$w/out.msh" --require-positive \
      > "$w/hc.txt" 2>&1; then hc=PASS; else hc=FAIL; fi
  fi
  valid=$(key "$w/s.json" valid)
  [ $rs -eq 0 ] || [ $rs -eq 4 ] || valid="false(exit $rs)"
  [ -n "$valid" ] || valid=false
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$i" "$f" \
    "$(key "$w/s.json" surface_faces)" "$(key "$w/s.json" hexes)" "$valid" \
    "$(key "$w/s.json" energy)" "$(key "$w/e.json" energy)" \
    "$(key "$w/s.json" energy_reduction_pct)" \
    "$(key "$w/s.json" min_sicn)" "$(key "$w/e.json" min_sicn)" \
    "$(key "$w/s.json" mean_sicn)" "$(key "$w/e.json" mean_sicn)" \
    "$(key "$w/s.json" inverted)" "$(key "$w/e.json" inverted)" \
    "$(key "$w/s.json" subproblems)" "$(key "$w/s.json" subproblems_proved)" \
    "$(key "$w/s.json" time_geometry_per_10k_hexes)" \
    "$(key "$w/s.json" time_total_per_10k_hexes)" \
    "$(key "$w/e.json" time_total_per_10k_hexes)" \
    "$(key "$w/s.json" wall_min_sicn)" "$(key "$w/s.json" poor_hexes)" \
    "$(key "$w/e.json" poor_hexes)" "$(key "$w/s.json" geometry_budget_hit)" \
    "$(key "$w/s.json" thinned_vertices)" "$(key "$w/s.json" full_thickness_fraction)" \
    "$(key "$w/s.json" simplified_vertices)" "$(key "$w/s.json" degrade_energy)" \
    "$(key "$w/s.json" stuck_vertices)" "$(key "$w/s.json" time_total)" \
    "$(key "$w/s.json" overlaps)" "$(key "$w/s.json" outside_nodes)" "$hc" >> "$w/rows"
  echo "corpus: done (exit $rs / $re): $(tail -n 1 "$w/rows")" >&2
  [ $re -eq 0 ] || [ $re -eq 4 ] || echo "corpus: $f: the extrusion run exited $re" >&2
}
# HBL_CORPUS_JOBS workers share the list round-robin (meshes are independent)
k=0
while [ $k -lt "$JOBS" ]; do
  mkdir -p "$tmp/w$k"
  : > "$tmp/w$k/rows"
  (
    awk -v j="$JOBS" -v k=$k '(NR - 1) % j == k { print NR "\t" $0 }' "$tmp/files" |
      while IFS="$(printf '\t')" read -r i f; do run_mesh "$i" "$f" "$tmp/w$k" "$@"; done
  ) &
  k=$((k + 1))
done
wait
cat "$tmp"/w*/rows | sort -n | cut -f2- > "$tmp/rows"
printf 'mesh\tfaces\thexes\tvalid\tE\tE_extrusion\treduction_pct\tmin_sicn\tmin_sicn_extrusion\tmean_sicn\tmean_sicn_extrusion\tinverted\tinverted_extrusion\tsubproblems\tproved\tgeom_s_per_10k\ttotal_s_per_10k\ttotal_s_per_10k_extrusion\twall_min_sicn\tpoor_hexes\tpoor_hexes_extrusion\tgeometry_budget_hit\tthinned\tfull_thickness_fraction\tsimplified\tdegrade_energy\tstuck_vertices\ttotal_s\toverlaps\toutside_nodes\thexcheck\n'
cat "$tmp/rows"
[ -s "$tmp/rows" ] || { echo "corpus: no mesh found in $DIR" >&2; exit 0; }
echo
awk -F'\t' '
function num(x) { return x != "" && x != "null" }
function median(a, n,   i, j, t) {
  for (i = 2; i <= n; i++) { t = a[i]; for (j = i - 1; j >= 1 && a[j] > t; j--) a[j + 1] = a[j]; a[j + 1] = t }
  return n == 0 ? "n/a" : (n % 2 ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2)
}
{ N++
  if ($4 == "true") valid++
  if (num($7) && num($6) && $6 + 0 > 0) { r[++nr] = $7 + 0; rs += $7; if (nr == 1 || $7 + 0 < rmin) rmin = $7 + 0; if (nr == 1 || $7 + 0 > rmax) rmax = $7 + 0 }
  else if (num($6)) nozero++
  if (num($8) && num($9)) { nq++; if ($8 + 0 > $9 + 0) better++; else if ($8 + 0 == $9 + 0) same++
    smin += $8; smine += $9; smean += $10; smeane += $11 }
  if (num($12) && $12 + 0 > 0) inv++
  if (num($13) && $13 + 0 > 0) inve++
  if (num($12) && num($13) && $12 + 0 == 0 && $13 + 0 > 0) fixed++
  if (num($16)) g[++ng] = $16 + 0
  if (num($17)) t[++nt] = $17 + 0
  if ($22 == "true") budget++
  if (num($25) && $25 + 0 > 0) simp++
  if (num($19) && $19 + 0 <= 0) badwall++
  if (num($29) && $29 + 0 > 0) ovl++
  if (num($30) && $30 + 0 > 0) outs++
  if ($31 == "PASS") hcp++; else if ($31 == "FAIL") { hcf++; hcfl = hcfl " " $1 }
  if (num($28)) { tt[++ntt] = $28 + 0; if ($28 + 0 > tmax) { tmax = $28 + 0; tmaxm = $1 } }
}
END {
  printf "summary over %d meshes (paper section 5.1 on 114 MAMBO models in brackets)\n", N
  printf "  topologically valid layers        %d/%d   [114/114]\n", valid, N
  if (nr) printf "  energy reduction vs extrusion     mean %.1f%%, min %.1f%%, median %.1f%%, max %.1f%% over %d meshes with E_extrusion > 0 (%d have E_extrusion = 0)   [mean 95%%, min 68%%, median 98%%, max 100%%]\n", rs / nr, rmin, median(r, nr), rmax, nr, nozero
  if (nq) {
    printf "  min SICN better than extrusion    %d/%d (equal in %d)   [94/114]\n", better, nq, same
    printf "  mean of per-model min SICN        %.3f (extrusion %.3f)   [0.35]\n", smin / nq, smine / nq
    printf "  mean of per-model mean SICN       %.3f (extrusion %.3f)   [0.92]\n", smean / nq, smeane / nq
  }
  printf "  models with inverted hexes        %d (extrusion %d; inverted with extrusion only: %d)   [5, of which 4 also with extrusion; 5 only with extrusion]\n", inv, inve, fixed
  if (ng) printf "  geometry time per 10k hexes       median %.3f s, max %.3f s   [median 1.4 s, max 26 s]\n", median(g, ng), g[ng]
  if (nt) printf "  whole run time per 10k hexes      median %.3f s, max %.3f s\n", median(t, nt), t[nt]
  printf "  geometry budget hit               %d models; configurations simplified in %d; wall quads with SICN <= 0 in %d\n", budget, simp, badwall
  printf "  models with overlapping quads     %d; with inner nodes outside the volume %d\n", ovl, outs
  if (hcp + hcf) printf "  hexcheck --require-positive       %d passed, %d failed%s\n", hcp, hcf, hcfl
  if (ntt) printf "  whole run wall time               median %.1f s, max %.1f s (%s)\n", median(tt, ntt), tmax, tmaxm
}' "$tmp/rows"
