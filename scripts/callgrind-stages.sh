#!/usr/bin/env bash
# Instructions per frame per tracker stage, from callgrind's inclusive costs of the stage
# functions divided by how often they ran. Only Tracker::processFrame is collected
# (--toggle-collect), so image loading and PNG decoding, which happen outside it, are excluded.
#
#   scripts/callgrind-stages.sh [--build DIR] bench
#       bench_tracker's recorded 752x480 sequence (300 frames, ground-truth depth for new
#       points: tracking only, no depth filter)
#   scripts/callgrind-stages.sh [--build DIR] replay DATASET [MAX_FRAMES [REPLAY_OPTION...]]
#       flyvo-replay on a dataset (e.g. a flyvo-synth survey): monocular, with the depth-filter
#       update (and the undistortion of a distorted camera if a --config YAML sets
#       tracker.resample_to_pinhole: true); MAX_FRAMES defaults to 600
#   scripts/callgrind-stages.sh [--build DIR] creep SURVEY_DIR
#       bench_tracker's SurveyReplay over a whole flyvo-synth survey, collected over two
#       windows only (the first 500 tracking frames, the last 500 frames): one table each,
#       to compare the per-frame cost early and late in the sequence
#
# Prints one line per stage: instructions per call, calls, and instructions per tracking
# frame (a frame that ran sparse alignment). Needs valgrind and python3.
set -euo pipefail
cd "$(dirname "$0")/.."

build=build/release
if [[ ${1:-} == --build ]]; then
  build=$2
  shift 2
fi
mode=${1:-bench}
out=$(mktemp -d "${TMPDIR:-/tmp}/flyvo-callgrind.XXXXXX")
trap 'rm -rf "$out"' EXIT
collect='flyvo::frontend::Tracker::processFrame*'

case $mode in
  bench)
    cmd=("$build/bench/tracker/bench_tracker" --benchmark_filter='TrackerReplay/iterations:1')
    ;;
  replay)
    dataset=${2:?replay needs a dataset folder}
    cmd=("$build/src/app/flyvo-replay/flyvo-replay" --dataset "$dataset" --out "$out/replay"
         --max-frames "${3:-600}" "${@:4}")
    ;;
  creep)
    survey=${2:?creep needs a survey folder}
    export FLYVO_SURVEY_DIR=$survey  # not through env(1): valgrind does not follow the exec
    cmd=("$build/bench/tracker/bench_tracker" --benchmark_filter=SurveyReplay)
    ;;
  *)
    echo "callgrind-stages: unknown mode '$mode' (bench, replay or creep)" >&2
    exit 2
    ;;
esac
exe=${cmd[0]}
if [[ ! -x $exe ]]; then
  echo "callgrind-stages: $exe not built (cmake --build $build --target $(basename "$exe"))" >&2
  exit 2
fi

if [[ $mode == creep ]]; then
  # The benchmark switches instrumentation and collection on itself (client requests) and
  # dumps one profile per window.
  valgrind --tool=callgrind --callgrind-out-file="$out/cg.out" --instr-atstart=no --collect-atstart=no "${cmd[@]}" \
    >"$out/run.log" 2>&1 || { cat "$out/run.log" >&2; exit 1; }
  grep -E 'SurveyReplay' "$out/run.log" || true
  profiles=()
  for f in "$out"/cg.out*; do
    grep -qE '^desc: Trigger: Client Request: (first|last)500' "$f" && profiles+=("$f")
  done
  if [[ ${#profiles[@]} -ne 2 ]]; then
    echo "callgrind-stages: expected 2 window profiles, got ${#profiles[@]} (is bench_tracker built with valgrind/callgrind.h?)" >&2
    exit 1
  fi
else
  valgrind --tool=callgrind --callgrind-out-file="$out/cg.out" --toggle-collect="$collect" "${cmd[@]}" \
    >"$out/run.log" 2>&1 || { cat "$out/run.log" >&2; exit 1; }
  grep -E 'flyvo-replay: [0-9]+ frames|TrackerReplay/' "$out/run.log" || true
  profiles=("$out/cg.out")
fi

for profile in "${profiles[@]}"; do
[[ $mode == creep ]] && echo "== $(sed -n 's/^desc: Trigger: Client Request: //p' "$profile") =="
python3 - "$profile" <<'EOF'
import re
import sys

# Stage name -> callgrind function name (prefix of the demangled name).
stages = [
    ("undistort", "flyvo::vision::Undistorter::apply("),
    ("pyramid", "flyvo::vision::ImagePyramid::build("),
    ("sparse_align", "flyvo::frontend::SparseImageAlign::align("),
    ("reproject+feature_align", "flyvo::frontend::Reprojector::reproject("),
    ("pose", "flyvo::frontend::optimizePose("),
    ("structure", "flyvo::frontend::refinePoint("),
    ("depth_filter", "flyvo::mapping::DepthFilter::update("),
    ("keyframe", "flyvo::frontend::Tracker::addKeyframe("),
    ("keyframe_corners", "flyvo::frontend::Tracker::startSeeds"),  # FAST grid for new seeds
    ("reloc_indexing", "flyvo::reloc::Relocaliser::addKeyframe("),  # ORB + BoW of a keyframe
    ("pyramid_copies", "flyvo::vision::ImagePyramid::copyFrom("),  # keyframes, mapper jobs
    ("bootstrap", "flyvo::frontend::Tracker::initialise"),  # first frame / map from depth or two views
]
tracking = {"undistort", "pyramid", "sparse_align", "reproject+feature_align", "pose", "structure"}

names = {}  # function-name compression table (files and objects have their own; unused here)
def name_of(token):
    # "(id) name" defines a compressed name, "(id)" reuses it.
    m = re.match(r"\((\d+)\)(?: (.*))?", token)
    if not m:
        return token
    if m.group(2) is not None:
        names[m.group(1)] = m.group(2)
    return names.get(m.group(1), token)

# Inclusive cost of F = self cost of F + cost of the calls F makes; both are in the file.
# Recursion is not an issue for these stage functions.
self_cost = {}
call_cost = {}
calls_to = {}
fn = None
pending_call = None  # (callee, count) until the cost line that follows calls=
total = 0
with open(sys.argv[1]) as f:
    for line in f:
        line = line.rstrip("\n")
        if line.startswith("fn="):
            fn = name_of(line[3:])
        elif line.startswith("cfn="):
            callee = name_of(line[4:])
        elif line.startswith("calls="):
            pending_call = (callee, int(line[6:].split()[0]))
        elif line and (line[0].isdigit() or line[0] in "+-*"):
            parts = line.split()
            cost = int(parts[1]) if len(parts) > 1 else 0
            if pending_call is not None:
                callee, n = pending_call
                call_cost[fn] = call_cost.get(fn, 0) + cost
                calls_to[callee] = calls_to.get(callee, 0) + n
                pending_call = None
            else:
                self_cost[fn] = self_cost.get(fn, 0) + cost
                total += cost

def find(prefix):
    keys = [k for k in set(self_cost) | set(call_cost) if k.startswith(prefix)]
    incl = sum(self_cost.get(k, 0) + call_cost.get(k, 0) for k in keys)
    n = sum(calls_to.get(k, 0) for k in keys)
    return incl, n

rows = [(s, *find(p)) for s, p in stages]
frames = dict((s, n) for s, _, n in rows)["sparse_align"]
if frames == 0:
    sys.exit("callgrind-stages: no tracking frame ran (sparse alignment never called)")
print(f"collected {total:,} instructions in Tracker::processFrame; {frames} tracking frames")
print(f"{'stage':<26}{'instr/call':>14}{'calls':>8}{'M instr/tracking frame':>26}")
track_sum = 0
for s, incl, n in rows:
    per_frame = incl / frames
    if s in tracking:
        track_sum += per_frame
    per_call = incl / n if n else 0
    print(f"{s:<26}{per_call:>14,.0f}{n:>8}{per_frame / 1e6:>26.3f}")
cost = dict((s, incl) for s, incl, _ in rows)
per_tracking_frame = (total - cost["keyframe"] - cost["depth_filter"] - cost["bootstrap"]) / frames
print(f"{'tracking stages (undistort..structure)':<48}{track_sum / 1e6:>26.3f}")
print(f"{'tracking frame (processFrame - keyframe - depth filter - bootstrap)':<48}"
      f"{per_tracking_frame / 1e6:>7.3f}")
print(f"{'tracking frame + depth filter':<48}{(per_tracking_frame + cost['depth_filter'] / frames) / 1e6:>26.3f}")
print(f"{'all of processFrame (incl. keyframes, bootstrap)':<48}{total / frames / 1e6:>26.3f}")
# The relocaliser's keyframe indexing runs inside processFrame only with the sequential
# mapper (flyvo-replay); the threaded flyvo runs it on the mapper thread.
print(f"{'  without the relocaliser keyframe indexing':<48}{(total - cost['reloc_indexing']) / frames / 1e6:>26.3f}")
EOF
done
