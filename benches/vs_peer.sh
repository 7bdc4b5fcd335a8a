#!/usr/bin/env bash
# qcar's CPU backend side by side with the hand-vectorised C kernel of shared/peers
# (the speed a CPU can reach on this workload), in the same minute, on the same cores.
#
#   bash benches/vs_peer.sh [PEER_C_FILE]      (default: ../shared/peers/c_rk4.c)
#
# Environment: MEMBERS (131072), STEPS (256), PERIODS (4), ROUNDS (3), THREADS (2).
# Each round runs the peer and `qcar bench --backend cpu` back to back, for 2 threads
# and for 1; the table gives the median over rounds of each one's own median of 3.
set -euo pipefail

peer_src=${1:-../shared/peers/c_rk4.c}
members=${MEMBERS:-131072}
steps=${STEPS:-256}
periods=${PERIODS:-4}
rounds=${ROUNDS:-3}
threads=${THREADS:-2}

if [[ ! -f $peer_src ]]; then
    echo "vs_peer.sh: no peer kernel at $peer_src (pass its path)" >&2
    exit 2
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The build line of shared/peers/README.md (an absolute path: the file includes itself).
gcc -O3 -march=native -mprefer-vector-width=512 -ffast-math -fopenmp \
    -o "$work/c_rk4" "$(realpath "$peer_src")" -lm
cargo build --release --quiet
qcar=target/release/qcar

median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }

for t in "$threads" 1; do
    for r in $(seq "$rounds"); do
        for p in f64 f32; do
            # Column 7 of the peer's line: member-steps per second.
            "$work/c_rk4" "$members" "$steps" "$periods" "$p" shared "$t" 3 |
                awk -v t="$t" -v p="$p" '{print t, p, $7}' >>"$work/peer"
        done
        "$qcar" bench --backend cpu --kernels plain --members "$members" --steps-per-period "$steps" \
            --periods "$periods" --threads "$t" --csv "$work/q.csv" >/dev/null
        # CSV: backend,adapter,precision,kernel,members,steps_per_period,periods,seconds,rate
        # (the adapter is quoted and holds a comma: count from the end).
        tail -n +2 "$work/q.csv" | awk -F, -v t="$t" '{print t, $(NF - 6), $NF}' >>"$work/qcar"
    done
done

simd=$("$qcar" bench --backend cpu --kernels plain --members 4096 --periods 1 --repeat 1 --precision f64 |
    sed -n 's/^cpu *cpu (\([^,]*\),.*/\1/p')
echo "members $members, $steps steps per period, $periods periods, $rounds rounds; qcar cpu ($simd)"
printf '%-8s %-9s %12s %12s %7s\n' threads precision peer qcar ratio
for t in "$threads" 1; do
    for p in f64 f32; do
        a=$(awk -v t="$t" -v p="$p" '$1 == t && $2 == p {print $3}' "$work/peer" | median)
        b=$(awk -v t="$t" -v p="$p" '$1 == t && $2 == p {print $3}' "$work/qcar" | median)
        # A changed output format must stop the script, not print a ratio of zero.
        if [[ -z $a || -z $b || $a == 0 || $b == 0 ]]; then
            echo "vs_peer.sh: no $p rate for $t threads (peer '$a', qcar '$b')" >&2
            exit 1
        fi
        awk -v t="$t" -v p="$p" -v a="$a" -v b="$b" \
            'BEGIN {printf "%-8s %-9s %12.3e %12.3e %6.2fx\n", t, p, a, b, b / a}'
    done
done
for p in f64 f32; do
    one=$(awk -v p="$p" '$1 == 1 && $2 == p {print $3}' "$work/qcar" | median)
    many=$(awk -v t="$threads" -v p="$p" '$1 == t && $2 == p {print $3}' "$work/qcar" | median)
    awk -v p="$p" -v t="$threads" -v one="$one" -v many="$many" \
        'BEGIN {printf "qcar %s: %s threads give %.2fx the rate of 1\n", p, t, many / one}'
done
