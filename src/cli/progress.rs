//! Progress of long runs on stderr: a bar with rate and ETA on a terminal, a one-line
//! heartbeat every `--heartbeat` seconds when stderr is not a terminal (a batch log, a
//! Slurm job's output), nothing with `--quiet`.

use std::io::IsTerminal as _;
use std::sync::mpsc;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

use super::Console;
use crate::backend::Progress;

/// The default `--heartbeat`, s.
pub const DEFAULT_HEARTBEAT_S: f64 = 30.0;

/// A rate with three significant digits: `3.1/s`, `412/s`, `3.10k/s`, `2.47M/s`,
/// `13.0G/s` (indicatif's own prints four decimals).
pub fn rate_text(per_second: f64) -> String {
    let r = per_second.max(0.0);
    if !r.is_finite() {
        return "-".to_string();
    }
    if r < 10.0 {
        return format!("{r:.1}/s");
    }
    let (v, unit) = [(1e12, "T"), (1e9, "G"), (1e6, "M"), (1e3, "k")]
        .into_iter()
        .find(|(scale, _)| r >= *scale)
        .map_or((r, ""), |(scale, unit)| (r / scale, unit));
    let decimals = if v < 10.0 {
        2
    } else if v < 100.0 {
        1
    } else {
        0
    };
    format!("{v:.decimals$}{unit}/s")
}

/// A duration as `42 s`, `3 min 05 s`, `2 h 07 min`.
pub fn duration_text(d: Duration) -> String {
    let s = d.as_secs();
    if s < 60 {
        format!("{s} s")
    } else if s < 3600 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{} h {:02} min", s / 3600, (s % 3600) / 60)
    }
}

/// The time left at the mean rate so far, once there is something to go by (a second
/// and a tenth of the work, or ten seconds and a hundredth): a rate from the first
/// moments (set-up, the first chunk in flight, members that settle early) gives nonsense
/// such as "4 min" for an 11 s run.
pub fn eta(elapsed: Duration, done: u64, total: u64) -> Option<Duration> {
    let t = elapsed.as_secs_f64();
    let share = done as f64 / total.max(1) as f64;
    let enough = done > 0 && t >= 1.0 && (share >= 0.1 || (t >= 10.0 && share >= 0.01));
    if !enough || done >= total {
        return (done >= total && total > 0).then_some(Duration::ZERO);
    }
    Some(Duration::from_secs_f64(
        t * (total - done) as f64 / done as f64,
    ))
}

fn eta_key(state: &ProgressState, w: &mut dyn std::fmt::Write) {
    let text = match eta(state.elapsed(), state.pos(), state.len().unwrap_or(0)) {
        Some(left) => duration_text(left),
        None => "?".to_string(),
    };
    let _ = write!(w, "{text}");
}

fn rate_key(state: &ProgressState, w: &mut dyn std::fmt::Write) {
    let t = state.elapsed().as_secs_f64();
    let text = if t > 0.0 {
        rate_text(state.pos() as f64 / t)
    } else {
        "-".to_string()
    };
    let _ = write!(w, "{text}");
}

/// The heartbeat line, naming the phase: `progress: members settled 1600/4000 (40 %),
/// 320/s, 5 s elapsed, ETA 7 s` (the rate, elapsed time and ETA the phase's own); for an
/// open-ended phase (`total` 0: a continuation's points) the count alone,
/// `progress: continuation points 140, 35.0/s, 4 s elapsed`.
pub fn heartbeat_line(what: &str, done: u64, total: u64, elapsed: Duration) -> String {
    let percent = if total > 0 {
        100.0 * done as f64 / total as f64
    } else {
        0.0
    };
    let t = elapsed.as_secs_f64();
    let rate = if t > 0.0 {
        rate_text(done as f64 / t)
    } else {
        "-".into()
    };
    if total == 0 {
        return format!(
            "progress: {what} {}, {rate}, {} elapsed",
            indicatif::HumanCount(done),
            duration_text(elapsed)
        );
    }
    let left = eta(elapsed, done, total).map_or("?".to_string(), duration_text);
    format!(
        "progress: {what} {}/{} ({percent:.0} %), {rate}, {} elapsed, ETA {left}",
        indicatif::HumanCount(done),
        indicatif::HumanCount(total),
        duration_text(elapsed)
    )
}

/// `--verbose`'s line on a phase that ended: `phase: members settled 4000 in 2.14 s,
/// 1.9k/s`.
pub fn phase_line(what: &str, done: u64, elapsed: Duration) -> String {
    let t = elapsed.as_secs_f64();
    let rate = if t > 0.0 {
        format!(", {}", rate_text(done as f64 / t))
    } else {
        String::new()
    };
    format!(
        "phase: {what} {} in {t:.2} s{rate}",
        indicatif::HumanCount(done)
    )
}

/// The bar's look: a bar with percent, count, rate and ETA; for an open-ended phase
/// (`total` 0) a spinner with the count and rate.
fn style(total: u64) -> ProgressStyle {
    let template = if total == 0 {
        "{spinner} {msg} {human_pos}  {rate}"
    } else {
        "{bar:40} {percent:>3}% {msg} {human_pos}/{human_len}  {rate}  ETA {eta_sane}"
    };
    ProgressStyle::with_template(template)
        .map(|s| s.with_key("rate", rate_key).with_key("eta_sane", eta_key))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
}

/// Progress of one run: the bar (drawn only on a terminal) and, off a terminal, the
/// thread that prints the heartbeat.
struct Meter {
    bar: ProgressBar,
    /// With `--verbose`, the console each phase's summary line goes to as it ends.
    verbose: Option<Console>,
    /// The last phase's line was printed (finishing twice prints it once).
    done: bool,
    /// Stops the heartbeat thread (dropping it does too).
    stop: Option<mpsc::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Meter {
    fn new(out: &Console, total: u64, what: &str) -> Self {
        let what = what.to_string();
        let terminal = std::io::stderr().is_terminal();
        let target = if out.quiet() || !terminal {
            ProgressDrawTarget::hidden()
        } else {
            ProgressDrawTarget::stderr()
        };
        let bar = ProgressBar::with_draw_target(Some(total), target);
        bar.set_style(style(total));
        // The phase's name: the bar's message, which the heartbeat reads too.
        bar.set_message(what);
        let mut meter = Meter {
            bar,
            verbose: out.verbose().then_some(*out),
            done: false,
            stop: None,
            thread: None,
        };
        if let Some(every) = out.heartbeat().filter(|_| !out.quiet() && !terminal) {
            let (stop, stopped) = mpsc::channel::<()>();
            let bar = meter.bar.clone();
            let console = *out;
            meter.stop = Some(stop);
            meter.thread = std::thread::Builder::new()
                .name("qcar-heartbeat".into())
                .spawn(move || {
                    // A message or a closed channel ends it; a timeout is a beat.
                    while let Err(mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(every) {
                        console.note(heartbeat_line(
                            &bar.message(),
                            bar.position(),
                            bar.length().unwrap_or(0),
                            bar.elapsed(),
                        ));
                    }
                })
                .ok();
        }
        meter
    }

    /// `--verbose`'s line on the phase that ends now.
    fn phase_ended(&self) {
        if let Some(out) = &self.verbose {
            out.detail(phase_line(
                &self.bar.message(),
                self.bar.position(),
                self.bar.elapsed(),
            ));
        }
    }

    fn finish(&mut self) {
        if !self.done {
            self.done = true;
            self.phase_ended();
        }
        self.bar.finish_and_clear();
        self.stop.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Meter {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Progress over member-steps (ensembles).
pub struct Bar(std::sync::Mutex<Meter>, ProgressBar);

impl Bar {
    /// Progress for `total` member-steps.
    pub fn new(out: &Console, total: u64) -> Self {
        let meter = Meter::new(out, total, "member-steps");
        let bar = meter.bar.clone();
        Bar(std::sync::Mutex::new(meter), bar)
    }

    /// Removes the bar and stops the heartbeat.
    pub fn finish(&self) {
        if let Ok(mut m) = self.0.lock() {
            m.finish();
        }
    }
}

impl Progress for Bar {
    fn add(&self, member_steps: u64) {
        self.1.inc(member_steps);
    }
}

/// Progress over settled members (studies).
pub struct StudyBar(Bar);

impl StudyBar {
    /// Progress for `total` members.
    pub fn new(out: &Console, total: u64) -> Self {
        let meter = Meter::new(out, total, "members settled");
        let bar = meter.bar.clone();
        StudyBar(Bar(std::sync::Mutex::new(meter), bar))
    }

    /// Removes the bar and stops the heartbeat.
    pub fn finish(&self) {
        self.0.finish();
    }
}

impl StudyBar {
    /// A new phase: the bar starts again at 0 of `total` steps named `what`, with its own
    /// clock (so that its rate and ETA are the phase's).
    pub fn phase(&self, what: String, total: u64) {
        let bar = &self.0.1;
        if bar.position() > 0
            && let Ok(meter) = self.0.0.lock()
        {
            meter.phase_ended();
        }
        bar.reset();
        bar.set_length(total);
        bar.set_style(style(total));
        bar.set_message(what);
    }
}

/// Progress of one chunk of a checkpointed study (a map, a basin) on the run's bar: each
/// phase of the chunk names the chunk's items (`cells 0-39999 of 80000: rows seeded`).
pub struct ChunkProgress<'a> {
    /// The run's bar.
    pub bar: &'a StudyBar,
    /// The chunk, as the phases name it.
    pub label: String,
}

impl crate::studies::StudyProgress for ChunkProgress<'_> {
    fn settled(&self, members: u64) {
        crate::studies::StudyProgress::settled(self.bar, members);
    }

    fn total(&self, members: u64) {
        crate::studies::StudyProgress::total(self.bar, members);
    }

    fn phased(&self) -> bool {
        true
    }

    fn phase(&self, what: &str, total: u64) {
        let what = if self.label.is_empty() {
            what.to_string()
        } else {
            format!("{}: {what}", self.label)
        };
        self.bar.phase(what, total);
    }
}

impl crate::studies::StudyProgress for StudyBar {
    fn settled(&self, members: u64) {
        self.0.1.inc(members);
    }

    fn total(&self, members: u64) {
        self.0.1.set_length(members);
        self.0.1.set_style(style(members));
    }

    fn phase(&self, what: &str, total: u64) {
        StudyBar::phase(self, what.to_string(), total);
    }
}

/// The label of one chunk of `total` items of `what` (`cells`): `cells 0-9399 of 20000`,
/// or nothing where the chunk is the whole run.
pub fn chunk_label(what: &str, chunk: &std::ops::Range<usize>, total: usize) -> String {
    if chunk.len() == total {
        String::new()
    } else {
        format!(
            "{what} {}-{} of {total}",
            chunk.start,
            chunk.end.saturating_sub(1)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_print_three_significant_digits_at_most() {
        assert_eq!(rate_text(3.27), "3.3/s");
        assert_eq!(rate_text(412.4), "412/s");
        assert_eq!(rate_text(3100.0), "3.10k/s");
        assert_eq!(rate_text(2_470_000.0), "2.47M/s");
        assert_eq!(rate_text(1.3e10), "13.0G/s");
    }

    /// No ETA from the first moments; the mean rate's afterwards; zero when done.
    #[test]
    fn the_eta_waits_for_something_to_go_by() {
        let s = Duration::from_secs_f64;
        assert_eq!(eta(s(0.2), 50, 100), None, "too early");
        assert_eq!(eta(s(2.0), 0, 100), None, "nothing done");
        assert_eq!(eta(s(2.0), 1, 1000), None, "under a hundredth");
        assert_eq!(eta(s(2.0), 50, 1000), None, "under a tenth, early");
        assert_eq!(eta(s(2.0), 50, 100), Some(s(2.0)));
        assert_eq!(eta(s(20.0), 1, 1000), None, "under a hundredth, late");
        assert_eq!(
            eta(s(20.0), 10, 1000),
            Some(s(1980.0)),
            "ten seconds and a hundredth suffice"
        );
        assert_eq!(eta(s(0.1), 100, 100), Some(Duration::ZERO));
        assert_eq!(duration_text(s(3725.0)), "1 h 02 min");
        assert_eq!(duration_text(s(185.0)), "3 min 05 s");
        assert_eq!(
            heartbeat_line("members settled", 1600, 4000, s(5.0)),
            "progress: members settled 1,600/4,000 (40 %), 320/s, 5 s elapsed, ETA 7 s"
        );
        assert_eq!(
            heartbeat_line("continuation points", 140, 0, s(4.0)),
            "progress: continuation points 140, 35.0/s, 4 s elapsed"
        );
    }
}
