#!/usr/bin/env bash
# Regenerates the gallery: one figure of each kind qcar draws, each from the command
# shown beside it in docs/gallery.md (which this script writes too, so the commands shown
# are the commands run). CI runs it on every change, so the gallery stays current.
#
#   bash docs/gallery.sh                # with target/release/qcar
#   QCAR=target/debug/qcar bash docs/gallery.sh
#
# Each command runs in a scratch folder; the figures are copied to docs/gallery/ only
# when every command has succeeded, and the script fails if a figure is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
qcar=${QCAR:-target/release/qcar}
qcar=$(cd "$(dirname "$qcar")" && pwd)/$(basename "$qcar")
[[ -x $qcar ]] || { echo "gallery: no qcar at $qcar (cargo build --release first)" >&2; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
md=$work/gallery.md
declare -a figures=()

cat >"$md" <<'EOF'
# Gallery

One figure of each kind qcar draws, on the paper's vehicle, with the command that drew
it. `docs/gallery.sh` regenerates this page and its figures, and CI runs it, so what you
see here is what the current code draws. Every command also writes its CSVs; the figures
are PNG here, and SVG with `--plot NAME.svg`.

EOF

# section TITLE TEXT: a heading and a paragraph.
section() { printf '## %s\n\n%s\n\n' "$1" "$2" >>"$md"; }
# run ARGS...: runs `qcar ARGS` in the scratch folder and shows the command.
run() {
  printf '```console\n$ qcar %s\n```\n\n' "$*" >>"$md"
  (cd "$work" && "$qcar" "$@" -q)
}
# figure FILE NAME CAPTION: keeps a figure the last command drew as docs/gallery/NAME.
figure() {
  [[ -s $work/$1 ]] || { echo "gallery: $1 was not drawn" >&2; exit 1; }
  cp "$work/$1" "$work/keep-$2"
  figures+=("$2")
  printf '![%s](gallery/%s)\n\n' "$3" "$2" >>"$md"
}

section "Transmission function: jumps and hysteresis" \
  "Up and down sweeps at three amplitudes. From about 0.46 m the body resonance bends over and the two sweeps jump at different frequencies (vertical lines, in each amplitude's colour); the grey dotted line is the linear closed form."
run sweep --phi0 0.05,0.3,1 --nf 150 --out sweep --plot sweep.png
figure sweep.png sweep.png "Body and wheel transmissibility against frequency"

section "Continuation: the bifurcation diagram" \
  "Periodic orbits followed through their folds by pseudo-arclength continuation, at two amplitudes. Stable and unstable stretches differ in colour and dash; each special point is a ring labelled as in AUTO or MATCONT (LP: a fold) with its branch and its point, the row of the events CSV."
run continue --phi0 0.5,1 --out continue --plot continue.png
figure continue.png continue.png "Branches of periodic orbits with labelled folds"

section "Fold curves: where hysteresis begins" \
  "The two folds of the body resonance, followed in the (f, phi0) plane until they meet at the cusp. Between them two stable orbits coexist (shaded)."
run folds --out folds --plot folds.png
figure folds.png folds.png "Fold curves, hysteresis wedge and cusp"

section "... and where there is none" \
  "Below the cusp the search finds no fold, and the figure says so instead of staying empty."
run folds --phi0-max 0.3 --out nofold --plot nofold.png
figure nofold.png folds_none.png "A fold search that finds nothing"

section "Maps: coexisting attractors" \
  "A frequency x amplitude map from several initial states per cell (multistart), with the fold curves above drawn over it: two attractors coexist between them."
run map --nf 48 --ny 24 --phi0-min 0.05 --phi0-max 1.5 --f-min 0.3 --f-max 3 --ics 3 \
  --folds folds_curves.csv --out map --plot map.png
figure map_attractors.png map_attractors.png "Number of coexisting attractors"

section "Maps: signed quantities" \
  "The largest Lyapunov exponent on a diverging scale about zero, with its zero contour (where it is crossed), and the least stable multiplier with the |mu| = 1 stability boundary."
figure map_lyapunov.png map_lyapunov.png "Largest Lyapunov exponent"
figure map_max_abs_mu.png map_max_abs_mu.png "Largest Floquet multiplier modulus"

section "Maps: transmissibility and lift-off" \
  "The largest body transmissibility on a log colour scale, and the share of the period in which the tyre force exceeds the wheel load (where the smooth tyre model is unphysical)."
figure map_transmissibility_x1.png map_transmissibility_x1.png "Largest body transmissibility"
figure map_contact_lost.png map_contact_lost.png "Contact loss"

section "Basin of attraction" \
  "Initial states (x1, v1) coloured by the attractor they reach, at a point of the map where two coexist; each attractor's stroboscopic points are ringed."
run basin --f 1.2 --phi0 1.2 --res 100x75 --out basin --plot basin.png
figure basin.png basin.png "Basins of two coexisting periodic orbits"

section "Stroboscopic (Poincare) map" \
  "One member sampled once per forcing period: the transient in grey, then the settled points, which here lie on top of each other on a period-1 orbit."
run strobe --f 1 --phi0 1 --out strobe --plot strobe.png
figure strobe_x1v1.png strobe.png "Stroboscopic map of the body"

section "Road: ride comfort and road holding" \
  "A class C road (ISO 8608) at six speeds, four realisations each: the ISO 2631-1 weighted body acceleration over the comfort bands, and the dynamic load coefficient."
run road --speed 30km/h:130km/h:6 --realizations 4 --out road --plot road.png
figure road.png road.png "Ride comfort and road holding against speed"

section "Road: one speed" \
  "At one speed the members, the mean and its 95 % interval."
run road --speed 80km/h --realizations 8 --out road80 --plot road80.png
figure road80.png road_one_speed.png "Ride comfort at 80 km/h"

section "The paper's study" \
  "\`qcar paper\` regenerates the paper's figures and checks its claims; its lift-off figure shades the band where the tyre would leave the road."
run paper --out paper/
figure paper/fig_lift_off.png paper_lift_off.png "Lift-off band of the paper's vehicle"

# Every figure drawn, none left over from an earlier gallery: replace the folder whole.
new=$work/new
mkdir -p "$new"
for f in "${figures[@]}"; do
  cp "$work/keep-$f" "$new/$f"
done
cp "$md" "$new/../gallery.md.new"
rm -rf "$root/docs/gallery"
cp -r "$new" "$root/docs/gallery"
mv "$new/../gallery.md.new" "$root/docs/gallery.md"
echo "gallery: ${#figures[@]} figures in docs/gallery/, docs/gallery.md"
