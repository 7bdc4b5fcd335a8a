#!/usr/bin/env bash
# One short, prepared run on a machine with a real GPU (minutes of borrowed time): its
# adapters, `qcar bench` on the GPU and the CPU, and the GPU instances of the conformance suite.
# Build everything beforehand, where cargo and the crates are:
#
#   cargo build --release && cargo test --release --no-run --test conformance --test gpu_backend
#   conformance=$(ls -t target/release/deps/conformance-* | grep -v '\.d$' | head -1)
#   gpu=$(ls -t target/release/deps/gpu_backend-* | grep -v '\.d$' | head -1)
#   QCAR=target/release/qcar CONFORMANCE=$conformance GPU_TESTS=$gpu bash benches/device.sh
#
# (with the `device` tool: carry target/release/qcar and that test binary.)
#
# Writes devices.txt, bench_gpu.csv, bench_cpu.csv and conformance.txt to $OUT (default
# ./device-out); MEMBERS sets the GPU bench's sizes. Each step has its own time limit, so
# one that hangs cannot eat the rest.
set -uo pipefail

qcar=${QCAR:-target/release/qcar}
out=${OUT:-device-out}
mkdir -p "$out"
step() {
    local limit=$1 name=$2
    shift 2
    echo "== $name"
    timeout "$limit" "$@" 2>&1 | tee "$out/$name.txt"
    echo "== $name: exit ${PIPESTATUS[0]}"
}

step 60 devices "$qcar" devices
step 240 bench_gpu "$qcar" bench --backend gpu --members "${MEMBERS:-65536,262144,1048576}" \
    --periods 16 --repeat 3 --csv "$out/bench_gpu.csv"
step 90 bench_cpu "$qcar" bench --backend cpu --members 262144 --periods 16 --csv "$out/bench_cpu.csv"
export QCAR_REQUIRE_GPU=1
if [[ -n ${CONFORMANCE:-} ]]; then
    # The suite's GPU instances only: the CPU ones need no borrowed time.
    step 240 conformance "$CONFORMANCE" gpu_ --nocapture --test-threads 1
fi
if [[ -n ${GPU_TESTS:-} ]]; then
    step 180 gpu_backend "$GPU_TESTS" --nocapture --test-threads 1
fi
