#!/bin/bash
# Speed of a rotrack preset against OpenCV's NanoTrack v2 through ../shared/bench/harness.py, with
# each sequence run by both trackers back to back in alternating order, so that a slow minute of a
# shared machine lands on both; then compare.py --speed-ratio 1.0 on the merged results. With
# ROUNDS=N (default 1) every sequence pair runs N times and each tracker keeps its fastest run of a
# sequence (the run least disturbed by the machine's other tenants; the results are deterministic).
#
#   [ROUNDS=N] scripts/alternate_fps.sh OUT_DIR [PRESET] [DATA]
#
# Needs ../shared/bench/setup_env.sh's peer venv (PEERENV), a release build and the network files
# (ROTRACK_MODELS, default ../shared/models/nanotrackv2). Exit status: compare.py's.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:?usage: scripts/alternate_fps.sh OUT_DIR [PRESET] [DATA]}
preset=${2:-nano-dsr}
data=${3:-$root/../shared/data/sequences}
bench=$root/../shared/bench
py=${PEERENV:-$HOME/.cache/rotrack-bench/peerenv}/bin/python
export ROTRACK_MODELS=${ROTRACK_MODELS:-$root/../shared/models/nanotrackv2}
mine="trax:$root/target/release/rotrack serve --preset $preset"
rounds=${ROUNDS:-1}
mkdir -p "$out/runs"
i=0
for round in $(seq "$rounds"); do
  for dir in "$data"/*/; do
    s=$(basename "$dir")
    if (( i % 2 == 0 )); then order="peer mine"; else order="mine peer"; fi
    i=$((i + 1))
    for who in $order; do
      tracker=nanotrack
      [[ $who == mine ]] && tracker=$mine
      "$py" "$bench/harness.py" --data "$data" --seqs "$s" --tracker "$tracker" --mode ope \
        --out "$out/runs/$who-$s-$round.json" > /dev/null
    done
  done
done
"$py" - "$out" "$mine" <<'PY'
import glob, json, os, sys
out, mine = sys.argv[1], sys.argv[2]
for who, name in (('peer', 'nanotrack'), ('mine', mine)):
    res = {}
    for f in sorted(glob.glob(os.path.join(out, 'runs', who + '-*.json'))):
        for seq, r in json.load(open(f))['results'].items():
            if seq not in res or r.get('ope_secs', 0) < res[seq].get('ope_secs', 0):
                res[seq] = r
    json.dump({'tracker': name, 'results': res}, open(os.path.join(out, who + '.json'), 'w'), indent=1)
PY
"$py" "$bench/compare.py" --speed-ratio 1.0 "$out/mine.json" "$out/peer.json"
