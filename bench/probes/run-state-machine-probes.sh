#!/usr/bin/env bash
# One device session's state-machine measurements, on the GPU host, from a bundle made by
# scripts/gpu-bundle with two builds: `main` (the commit under test) and `probe` (the same commit
# with state-machine-ablations.patch applied):
#
#   scripts/gpu-bundle .gpu main=build/dev/server/tools/posecast/posecast probe=/path/to/patched/posecast
#   (on the host)  bench/probes/run-state-machine-probes.sh .gpu OUTDIR
#
# Prints one line per run (state_machine ms, its roofline fraction, registers and local memory)
# and appends each run's JSON to OUTDIR/runs.jsonl: main's state machines alone with shader
# statistics, then alternating with the probe's variant 0, then every ablation (1-9), main at
# workgroups of 512, 768 and 1,024, then `posecast parity` on the interruption and complete rigs. About 20 s per run on an H100.
# POSECAST_PROBE_DEVICE / _UNITS / _WARMUP override the device (NVIDIA), the units (1M) and the
# warm-up (2 s), e.g. for a dry run on lavapipe.
set -uo pipefail
bundle=$1
out=${2:-.}
mkdir -p "$out"
# shellcheck disable=SC1091
source "$bundle/env.sh"
gpu=$(nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader 2>/dev/null | head -1)
echo "$gpu"
bw=3350
case "$gpu" in *H200*) bw=4800 ;; esac
device=${POSECAST_PROBE_DEVICE:-NVIDIA}
bench=(bench vulkan --device "$device" --bandwidth "$bw" --json --no-writes
       --warmup-seconds "${POSECAST_PROBE_WARMUP:-2}" --seconds 2 --units "${POSECAST_PROBE_UNITS:-1000000}"
       --workload dense64 --state-machines-only --shader-stats)
main=$bundle/bin_main/posecast
probe=$bundle/bin_probe/posecast
run() {  # tag, then the command
  local tag=$1 line
  shift
  line=$(timeout 120 "$@" 2>>"$out/log.txt")
  echo "{\"tag\": \"$tag\", \"r\": ${line:-null}}" >>"$out/runs.jsonl"
  echo "$tag $(echo "$line" | python3 -c '
import sys, json
d = json.load(sys.stdin)
s = d.get("shader_statistics", {}).get("state_machine", {})
print(round(d["passes"]["state_machine"], 4), d["roofline"]["state_machine"]["fraction"],
      s.get("Register Count"), int(s.get("Local Memory Size", "0")) % 65536)' 2>&1 | tail -1)"
}
for i in 1 2 3; do
  run "main $i" "$main" "${bench[@]}"
  run "probe-0 $i" env POSECAST_GPU_SM_ABLATION=0 "$probe" "${bench[@]}"
done
for a in 1 2 3 4 5 6 7 8 9; do run "probe-$a" env POSECAST_GPU_SM_ABLATION=$a "$probe" "${bench[@]}"; done
run "probe-0 last" env POSECAST_GPU_SM_ABLATION=0 "$probe" "${bench[@]}"
# Larger workgroups make the driver fit fewer registers per invocation (65,536 per SM / size):
# more warps resident, or spills.
for size in 512 768 1024; do run "main ls$size" env POSECAST_GPU_SM_LOCAL_SIZE=$size "$main" "${bench[@]}"; done
run "main last" "$main" "${bench[@]}"
for rig in tests/data/controllers/interrupts/rig.json tests/data/controllers/complete/rig.json; do
  echo "parity $rig: $(timeout 120 "$main" parity --device "$device" --rig "$rig" --units 1000 --ticks 300 2>&1 | tail -1)"
done
