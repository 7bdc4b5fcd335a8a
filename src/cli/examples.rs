//! The examples under each command's `--help`: the study that command runs, in a few
//! typical forms. A test runs every one of them in order (a later one may read what an
//! earlier one wrote), so each is kept small enough to run in seconds.

pub const MODES: &str = "\
Examples:
  # Natural frequencies, damping ratios and shapes of the paper's vehicle
  qcar modes
  # The same as CSV, for a heavier body
  qcar modes --param m_body=500 --csv";

pub const PARAMS: &str = "\
Examples:
  # The parameters in SI units and the static wheel load
  qcar params
  # With the dimensionless groups and the step rule at 1 Hz, 5 cm
  qcar params --f 1 --phi0 0.05";

pub const SIMULATE: &str = "\
Examples:
  # 200 forcing periods at 1 Hz, 5 cm: simulate.csv and the stroboscopic points
  qcar simulate --f 1 --phi0 5cm --periods 200 --strobe-out strobe_points.csv
  # From a start of your own, with the adaptive DOP853 integrator
  qcar simulate --f 0.8 --phi0 1 --y0 0.5,0,0,0 --method dop853 --out dop.csv";

pub const ENSEMBLE: &str = "\
Examples:
  # 4096 members over 0.3-30 Hz on the best engine
  qcar ensemble --phi0 0.05
  # With Floquet multipliers and Lyapunov exponents, on the CPU
  qcar ensemble --nf 512 --phi0 0.5 --floquet --lyapunov --backend cpu
  # On the GPU in f32
  qcar ensemble --nf 1024 --backend gpu --precision f32";

pub const SWEEP: &str = "\
Examples:
  # Transmission functions up and down at 5 cm and 1 m: sweep.csv, sweep_jumps.csv, sweep.png
  qcar sweep --phi0 5cm,1m
  # Your own vehicle, with each jump's branch and events continued
  qcar sweep --param m_body=350 --param e_s=250 --phi0 1 --nf 100 --explain --out my_car
  # Every attractor at each frequency (16 starts each)
  qcar sweep --phi0 1 --f-min 0.3 --f-max 3 --nf 40 --ics 16 --out multi";

pub const PAPER: &str = "\
Examples:
  # The paper's study of its case study into paper/
  qcar paper
  # The same study for another vehicle
  qcar paper --param m_body=350 --out paper_350kg";

pub const STROBE: &str = "\
Examples:
  # 5000 stroboscopic points at 1 Hz: the period and the transient
  qcar strobe
  # Two starts at 0.8 Hz, 1 m, where two orbits coexist
  qcar strobe --f 0.8 --phi0 1 --y0 0,0,0,0 --y0 3,0,0,0 --periods 500 --out two";

pub const MAP: &str = "\
Examples:
  # Coexisting attractors over frequency x amplitude (map_cells.csv, map_attractors.csv, figures)
  qcar map --nf 30 --ny 15
  # With the fold curves drawn over it
  qcar folds --out folds
  qcar map --nf 30 --ny 15 --folds folds_curves.csv --out with_folds
  # Over a damper coefficient instead of the amplitude
  qcar map --nf 30 --ny 10 --y-param b_s --y-min 100 --y-max 1000 --phi0 0.5 --out damping
  # Half of a map, as one task of a cluster job (then qcar merge)
  qcar map --nf 30 --ny 15 --shard 0/2 --out part";

pub const BASIN: &str = "\
Examples:
  # Basins in the (x1, v1) plane at 0.8 Hz, 1 m
  qcar basin --res 80x60
  # In the wheel's plane, elsewhere
  qcar basin --f 1.2 --phi0 1.2 --plane x2:v2 --res 60x40 --out wheel";

pub const ORBIT: &str = "\
Examples:
  # The period-1 orbit at 1 Hz, 5 cm, with its Floquet multipliers
  qcar orbit
  # The upper orbit at 0.8 Hz, 1 m, by Newton from a start in its basin
  qcar orbit --f 0.8 --phi0 1 --y0 0,80,0,0 --out upper.csv";

pub const CONTINUE: &str = "\
Examples:
  # The branch of period-1 orbits over 0.3-30 Hz at 1 m: folds, doublings, tori
  qcar continue --phi0 1
  # Every attractor's branch at 0.8 Hz and 1.2 Hz
  qcar continue --phi0 1 --f-max 3 --from-attractors 0.8,1.2 --out all
  # With the wheel free to leave the road
  qcar continue --phi0 0.1 --f-min 5 --f-max 25 --contact unilateral --out lift";

pub const FOLDS: &str = "\
Examples:
  # Fold curves and cusps in (f, phi0): where hysteresis begins
  qcar folds
  # Near the wheel resonance
  qcar folds --f-min 5 --f-max 30 --phi0-max 2.5 --out wheel";

pub const ROAD: &str = "\
Examples:
  # Ride comfort and road holding on a class C road at 10, 20, 30 m/s
  qcar road
  # At 80 km/h on a class D road, with lift-off
  qcar road --class D --speed 80km/h --contact unilateral --out d80
  # Over a bump 8 cm high and 0.6 m long
  qcar road --bump 0.08,0.6 --speed 5:15:3 --out bump";

pub const MERGE: &str = "\
Examples:
  # The two halves of a map (from a job array), then the whole map
  qcar map --nf 30 --ny 15 --shard 0/2 --out m
  qcar map --nf 30 --ny 15 --shard 1/2 --out m
  qcar merge m.shard-0-of-2.json m.shard-1-of-2.json --out m";

pub const DEVICES: &str = "\
Examples:
  # The adapters, their backends and whether they run f64
  qcar devices";

pub const BENCH: &str = "\
Examples:
  # Member-steps per second of the CPU engine
  qcar bench --backend cpu --members 16384 --periods 10
  # Every engine, with the tangent kernels beside the plain one
  qcar bench --backend all --members 16384 --periods 10 --kernels plain,floquet,lyapunov --csv bench.csv";

pub const RERUN: &str = "\
Examples:
  # A sweep, then the same run again from its sidecar into another prefix
  qcar sweep --phi0 0.05 --nf 50 --out first
  qcar rerun first.meta.json --out again";

pub const COMPLETIONS: &str = "\
Examples:
  # bash, for this user
  qcar completions bash > ~/.local/share/bash-completion/completions/qcar
  # zsh: a file named _qcar in a folder of $fpath
  qcar completions zsh > ~/.zfunc/_qcar";

pub const MAN: &str = "\
Examples:
  # qcar.1 and one page per command beside ~/.cargo/bin, where man looks for its pages
  qcar man ~/.cargo/share/man/man1";
