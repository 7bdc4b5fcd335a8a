//! One engine, opened once, that runs any study: the backend chosen (auto, cpu, gpu or
//! reference) with its precision and options, and for every run a progress receiver and a
//! cancellation token. A program (the Python package, a GUI) holds an [`Engine`] and calls
//! its studies; the command line does the same with the flags' specifications.

use crate::backend::{self, Backend, BackendChoice, GpuOptions, Progress, Reason, Selected};
use crate::ensemble::{Ensemble, EnsembleResult, Plan, Precision, RunConfig};
use crate::error::{Cancel, Result};

use super::StudyProgress;
use super::basin::{BasinResult, BasinSpec, label_basin, run_basin};
use super::checkpoint::{NoCheckpoint, chunk_items, run_chunked};
use super::continuation::{
    AttractorSearch, Branch, ContinuationSpec, FoundAttractor, continue_all,
};
use super::folds::{FoldSpec, Folds, fold_curves_watched};
use super::map::{Cell, MapSpec, SEED_SLOTS, run_map};
use super::orbit::{Orbit, OrbitSpec, find_orbit};
use super::road::{RoadResult, RoadSpec, prepare_road, run_road};
use super::simulate::{SimulateSpec, Trajectory, simulate_to_table};
use super::strobe::{StrobeMember, StrobeSpec, run_strobe_watched};
use super::sweep::{
    SweepResult, SweepSpec, assemble_sweep, chunk_amplitudes, members_per_amplitude,
    run_sweep_parts,
};

/// How to open an engine. The default is the command line's: `auto`, f64, every core.
#[derive(Debug, Clone, Default)]
pub struct EngineOptions {
    /// Which engine.
    pub backend: BackendChoice,
    /// Floating-point precision of the runs (the reference engine computes in f64).
    pub precision: Precision,
    /// CPU worker threads (`None`: one per core).
    pub threads: Option<usize>,
    /// GPU adapter, by index or part of its name (`None`: the best one).
    pub adapter: Option<String>,
    /// GPU dispatch options.
    pub gpu: GpuOptions,
}

/// An open engine and the precision its studies run in.
pub struct Engine {
    selected: Selected,
    precision: Precision,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("backend", &self.selected.backend.describe())
            .field("precision", &self.precision)
            .finish()
    }
}

/// A study's progress with the run's own cancellation token: what the engine hands the
/// study in place of the caller's receiver.
struct Watched<'a> {
    inner: &'a dyn StudyProgress,
    cancel: &'a Cancel,
    /// Whether each run of the mapper shows its own phases (a map's or basin's chunk), or
    /// only counts members settled on the study's one phase (a sweep's many small runs).
    phased: bool,
}

impl StudyProgress for Watched<'_> {
    fn settled(&self, members: u64) {
        self.inner.settled(members);
    }
    fn total(&self, members: u64) {
        self.inner.total(members);
    }
    fn phase(&self, what: &str, total: u64) {
        self.inner.phase(what, total);
    }
    fn advance(&self, steps: u64) {
        self.inner.advance(steps);
    }
    fn phased(&self) -> bool {
        self.phased
    }
    fn cancel(&self) -> Option<&Cancel> {
        Some(self.cancel)
    }
}

/// One part of a study (a branch of several) on the study's progress: its phases named
/// after the part (`branch 2 of 3: continuation points`).
struct Labelled<'a> {
    inner: &'a Watched<'a>,
    label: String,
}

impl StudyProgress for Labelled<'_> {
    fn settled(&self, members: u64) {
        self.inner.settled(members);
    }
    fn total(&self, members: u64) {
        self.inner.total(members);
    }
    fn phase(&self, what: &str, total: u64) {
        if self.label.is_empty() {
            self.inner.phase(what, total);
        } else {
            self.inner.phase(&format!("{}: {what}", self.label), total);
        }
    }
    fn advance(&self, steps: u64) {
        self.inner.advance(steps);
    }
    fn phased(&self) -> bool {
        true
    }
    fn cancel(&self) -> Option<&Cancel> {
        Some(self.inner.cancel)
    }
}

impl Progress for Watched<'_> {
    fn add(&self, member_steps: u64) {
        self.inner.advance(member_steps);
    }
    fn cancel(&self) -> Option<&Cancel> {
        Some(self.cancel)
    }
}

impl Engine {
    /// Opens the engine `options` ask for (`auto` calibrates a hardware GPU against the
    /// CPU, as the command line does).
    pub fn open(options: &EngineOptions) -> Result<Engine> {
        let selected = backend::select(
            options.backend,
            options.adapter.as_deref(),
            options.precision,
            options.threads,
            options.gpu,
        )?;
        Ok(Engine {
            selected,
            precision: options.precision,
        })
    }

    /// The CPU engine in f64 on every core: what needs no adapter.
    pub fn cpu() -> Result<Engine> {
        Engine::open(&EngineOptions {
            backend: BackendChoice::Cpu,
            ..EngineOptions::default()
        })
    }

    /// The backend, for a caller that builds its own plans.
    pub fn backend(&self) -> &dyn Backend {
        self.selected.backend.as_ref()
    }

    /// Why this backend was chosen.
    pub fn reason(&self) -> &Reason {
        &self.selected.reason
    }

    /// The precision asked for (the reference engine runs f64 whatever it is).
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// A sweep: every amplitude's sweeps, checkpoint-sized chunks of amplitudes at a time.
    ///
    /// ```
    /// use qcar::prelude::*;
    ///
    /// let engine = Engine::cpu()?;
    /// // The paper's vehicle at 5 cm, up and down through three frequencies.
    /// let spec = SweepSpec { frequencies: vec![0.5, 1.0, 2.0], ..SweepSpec::default() };
    /// let sweep = engine.sweep(&spec, &NoProgress, &Cancel::new())?;
    /// let table = sweep.table();
    /// assert_eq!(table.rows(), 6);
    /// assert_eq!(table.column("f_hz").map(|c| c.unit), Some("Hz"));
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn sweep(
        &self,
        spec: &SweepSpec,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<SweepResult> {
        spec.validate()?;
        let watched = Watched {
            inner: progress,
            cancel,
            phased: false,
        };
        // A forward and a back-check member per sweep and frequency, and the multistart
        // members: what the command line's bar counts.
        let members = spec.amplitudes.len() * members_per_amplitude(spec);
        progress.phase("members settled", members as u64);
        let per_chunk = chunk_amplitudes(spec.amplitudes.len(), members_per_amplitude(spec));
        let parts = run_chunked(
            0..spec.amplitudes.len(),
            per_chunk,
            &NoCheckpoint,
            |_| {},
            |chunk| {
                cancel.check()?;
                run_sweep_parts(self.backend(), spec, chunk, &watched)
            },
        )?;
        Ok(assemble_sweep(spec, parts))
    }

    /// The cells `cells` of a map (all of them: `0..spec.cell_count()`), in the chunks a
    /// command-line run takes (a cell's result does not depend on them).
    ///
    /// ```
    /// use qcar::prelude::*;
    ///
    /// let engine = Engine::cpu()?;
    /// let spec = MapSpec {
    ///     f: AxisSpec { min: 0.5, max: 2.0, n: 3, log: true },
    ///     y: AxisSpec { min: 0.05, max: 0.5, n: 2, log: true },
    ///     ics: 2,
    ///     ..MapSpec::default()
    /// };
    /// let cells = engine.map(&spec, 0..spec.cell_count(), &NoProgress, &Cancel::new())?;
    /// assert_eq!(cells.len(), 6);
    /// let table = qcar::studies::map::cells_table(&spec, &cells);
    /// assert_eq!(table.rows(), 6);
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn map(
        &self,
        spec: &MapSpec,
        cells: std::ops::Range<usize>,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<Vec<Cell>> {
        spec.validate()?;
        let watched = Watched {
            inner: progress,
            cancel,
            phased: true,
        };
        let per_chunk = chunk_items(cells.len(), spec.ics + SEED_SLOTS, spec.f.n);
        run_chunked(
            cells,
            per_chunk,
            &NoCheckpoint,
            |_| {},
            |chunk| {
                cancel.check()?;
                run_map(self.backend(), spec, chunk, &watched)
            },
        )
    }

    /// A basin, its pixels labelled by attractor.
    ///
    /// ```
    /// use qcar::prelude::*;
    ///
    /// let engine = Engine::cpu()?;
    /// // The paper's bistable point (0.8 Hz, 1 m) on a coarse 4 x 4 grid of body states.
    /// let spec = BasinSpec { res: (4, 4), ..BasinSpec::default() };
    /// let basin = engine.basin(&spec, &NoProgress, &Cancel::new())?;
    /// assert_eq!(basin.pixels_table(&spec).rows(), 16);
    /// assert!(!basin.attractors.is_empty());
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn basin(
        &self,
        spec: &BasinSpec,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<BasinResult> {
        spec.validate()?;
        let watched = Watched {
            inner: progress,
            cancel,
            phased: true,
        };
        let pixels = spec.pixel_count();
        let pixels = run_chunked(
            0..pixels,
            chunk_items(pixels, 1, 1),
            &NoCheckpoint,
            |_| {},
            |chunk| {
                cancel.check()?;
                run_basin(self.backend(), spec, chunk, &watched)
            },
        )?;
        Ok(label_basin(spec, pixels))
    }

    /// A road study: every realisation at every speed.
    ///
    /// ```
    /// use qcar::prelude::*;
    ///
    /// let engine = Engine::cpu()?;
    /// let spec = RoadSpec {
    ///     speeds: vec![80.0 / 3.6],
    ///     length: qcar::studies::road::RunLength::Distance(100.0),
    ///     ..RoadSpec::default()
    /// };
    /// let road = engine.road(&spec, &NoProgress, &Cancel::new())?;
    /// // Eight class C roads at 80 km/h, and their mean.
    /// assert_eq!(road.members_table().rows(), 8);
    /// assert_eq!(road.summary_table().rows(), 1);
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn road(
        &self,
        spec: &RoadSpec,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<RoadResult> {
        let prepared = prepare_road(spec, self.precision)?;
        let watched = Watched {
            inner: progress,
            cancel,
            phased: true,
        };
        progress.phase("member-steps", prepared.plan.member_steps());
        run_road(spec, &prepared, self.backend(), &watched)
    }

    /// The fold curves of the period-1 response in the (f, phi0) plane and their cusps
    /// (continuation on the reference integrator: no ensemble, so no backend).
    ///
    /// ```
    /// use qcar::prelude::*;
    ///
    /// let engine = Engine::cpu()?;
    /// // The paper's vehicle: its hysteresis wedge closes at a cusp near 0.46 m.
    /// let spec = FoldSpec { phi0_range: (0.3, 1.0), ..FoldSpec::default() };
    /// let folds = engine.folds(&spec, &NoProgress, &Cancel::new())?;
    /// let cusps = folds.cusps_table();
    /// assert_eq!(cusps.rows(), 1);
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn folds(
        &self,
        spec: &FoldSpec,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<Folds> {
        let watched = Watched {
            inner: progress,
            cancel,
            phased: true,
        };
        fold_curves_watched(spec, &watched)
    }

    /// Stroboscopic maps of a few members: every point `y(kT)`, each member's period and
    /// transient; its member-steps counted on `progress`.
    pub fn strobe(
        &self,
        spec: &StrobeSpec,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<Vec<StrobeMember>> {
        let watched = Watched {
            inner: progress,
            cancel,
            phased: true,
        };
        progress.phase("member-steps", 0);
        run_strobe_watched(self.backend(), spec, &watched)
    }

    /// Continuations in f at several amplitudes (one spec each) or one in phi0, with
    /// `search` from every periodic attractor a multistart ensemble on this engine finds:
    /// the branches as continued (each with its period-doubled branch, where switched
    /// onto) and the attractors, which name their branch by its index among them all.
    ///
    /// ```
    /// use qcar::prelude::*;
    /// use qcar::studies::continuation::{EventKind, FOLLOW_BEYOND};
    ///
    /// let engine = Engine::cpu()?;
    /// // The paper's vehicle at 1 m: its branch in f folds twice below 3 Hz.
    /// let spec = ContinuationSpec {
    ///     vehicle: VehicleParams::default(),
    ///     parameter: Parameter::Frequency { phi0: 1.0 },
    ///     range: (0.3, 3.0),
    ///     period: 1,
    ///     start: None,
    ///     steps_per_period: None,
    ///     max_points: 5000,
    ///     switch_at_period_doubling: false,
    ///     follow_beyond: FOLLOW_BEYOND,
    /// };
    /// let (branches, _) = engine.continuation(&[spec], None, &NoProgress, &Cancel::new())?;
    /// let folds = branches[0].events.iter().filter(|e| e.kind == EventKind::Fold).count();
    /// assert_eq!(folds, 2);
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn continuation(
        &self,
        specs: &[ContinuationSpec],
        search: Option<&AttractorSearch>,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<(Vec<Branch>, Vec<FoundAttractor>)> {
        let watched = Watched {
            inner: progress,
            cancel,
            phased: true,
        };
        continue_all(self.backend(), specs, search, |i| Labelled {
            inner: &watched,
            label: super::continuation::branch_label(i, specs.len()),
        })
    }

    /// A plain ensemble run: every member integrated for the run's periods, with its
    /// extremes over the recorded ones, its stroboscopic points and, where asked, its
    /// tangent dynamics (the engine's own work, with nothing settled or matched).
    ///
    /// ```
    /// use qcar::prelude::*;
    /// use qcar::ensemble::{Ensemble, RunConfig};
    ///
    /// let engine = Engine::cpu()?;
    /// let mut ens = Ensemble::new(VehicleParams::default());
    /// for f in [0.5, 1.0, 2.0] {
    ///     ens.push(Excitation { phi0: 0.05, f }, [0.0; 4]);
    /// }
    /// let run = RunConfig { transient_periods: 50, record_periods: 4, ..RunConfig::default() };
    /// let result = engine.ensemble(&ens, &run, &NoProgress, &Cancel::new())?;
    /// let table = qcar::studies::ensemble::members_table(&ens, &result, run.tangents);
    /// assert_eq!(table.rows(), 3);
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn ensemble(
        &self,
        ensemble: &Ensemble,
        run: &RunConfig,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<EnsembleResult> {
        let plan = Plan::new(ensemble, run)?;
        let watched = Watched {
            inner: progress,
            cancel,
            phased: true,
        };
        progress.phase("member-steps", plan.member_steps());
        cancel.check()?;
        self.backend().run_plan(&plan, &watched)
    }

    /// One vehicle integrated in f64 on the reference integrator (RK4, or the adaptive
    /// Dormand-Prince 8(5,3)), whatever the engine: its trajectory, every `every`-th step
    /// with the ground input and the derived outputs, its stroboscopic points and their
    /// period. Member-steps are counted on `progress`.
    ///
    /// ```
    /// use qcar::prelude::*;
    /// use qcar::studies::simulate::SimulateSpec;
    ///
    /// let spec = SimulateSpec { every: 100, ..SimulateSpec::default() };
    /// let run = Engine::cpu()?.simulate(&spec, &NoProgress, &Cancel::new())?;
    /// // 708 steps per period at 1 Hz (60 per period of the wheel mode): the start and
    /// // every 100th of 200 x 708 steps. At 5 cm the vehicle settles onto a period-1 orbit.
    /// assert_eq!(run.simulation.steps_per_period, 708);
    /// assert_eq!(run.table.rows(), 1 + 1416);
    /// assert_eq!(run.simulation.summary.period, Some(1));
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn simulate(
        &self,
        spec: &SimulateSpec,
        progress: &dyn StudyProgress,
        cancel: &Cancel,
    ) -> Result<Trajectory> {
        let watched = Watched {
            inner: progress,
            cancel,
            phased: true,
        };
        progress.phase(
            "member-steps",
            spec.periods.saturating_mul(spec.steps()?.into()),
        );
        simulate_to_table(spec, &watched)
    }

    /// A periodic orbit by Newton's method on the stroboscopic map, in f64 on the
    /// reference integrator whatever the engine, with its Floquet multipliers.
    ///
    /// ```
    /// use qcar::prelude::*;
    /// use qcar::studies::orbit::OrbitSpec;
    ///
    /// // The paper's vehicle at 1 Hz and 5 cm: a stable period-1 orbit.
    /// let orbit = Engine::cpu()?.orbit(&OrbitSpec::default(), &Cancel::new())?;
    /// assert!(orbit.is_stable() && orbit.residual < 1e-9);
    /// assert_eq!(orbit.table().rows(), 1);
    /// # Ok::<(), QcarError>(())
    /// ```
    pub fn orbit(&self, spec: &OrbitSpec, cancel: &Cancel) -> Result<Orbit> {
        // Newton's few iterations are not stopped inside: asked before and after.
        cancel.check()?;
        let orbit = find_orbit(spec)?;
        cancel.check()?;
        Ok(orbit)
    }
}
