#!/usr/bin/env bash
# CTest scripts.device_check.emulated: scripts/device_check.sh run --emulated against the build's cuda-emu, end to
# end, then its report: every step ran or says why not, the emulated marker is everywhere a time is, the CUDA
# tests ran (one process per suite) and passed, the maps were compared and the bench saw the graph captured.
set -euo pipefail
src=$1 build=$2
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
OUT=$out "$src/scripts/device_check.sh" run --emulated "$build"
py=${PYTHON:-python3}
"$py" - "$out/device_check.json" "$out/device_check.md" <<'PY'
import json, sys
rep = json.load(open(sys.argv[1]))
md = open(sys.argv[2]).read()
fail = []
if not rep.get("emulated") or "EMULATED" not in md or "cuda-emu" not in md:
    fail.append("the report does not mark its times as the emulation's")
steps = {s["step"]: s for s in rep["steps"]}
for name in ("bundle", "tests", "models", "frames", "correctness", "bench_fp16_own", "bench_fp32_own"):
    if steps.get(name, {}).get("rc") != 0:
        fail.append(f"step {name}: {steps.get(name)}")
for name in ("gpu", "memcheck", "racecheck", "ncu", "torch", "compile", "bench_fp16_cudnn"):
    if "skipped" not in steps.get(name, {}):
        fail.append(f"step {name} should be skipped with a reason: {steps.get(name)}")
if not rep["tests"] or any(c.get("failures") or not c.get("tests") for c in rep["tests"].values()):
    fail.append(f"tests: {rep['tests']}")
for model in ("compare_vits14", "compare_vits16"):
    maps = rep["correctness"].get(model, {}).get("maps", {})
    if set(maps) != {"fp32-own", "fp16-own", "bf16-own"} or any(not m["finite"] for m in maps.values()):
        fail.append(f"{model}: {maps}")
for name, b in rep["pixood"].items():
    g = b.get("graph") or {}
    if not b.get("emulated") or g.get("plans_captured") != 1 or not g.get("frames_replayed"):
        fail.append(f"bench {name}: {b}")
if fail:
    sys.exit("device_check.sh run --emulated:\n  " + "\n  ".join(fail))
print("device_check.sh run --emulated: report complete")
PY
test -s "$out/logs.tar.gz"
