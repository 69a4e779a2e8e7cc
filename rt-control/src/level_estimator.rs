//! `LevelEstimator`: the liquid level, the foam top and their rates at the
//! present tick, between camera frames.
//!
//! Perception reports a frame 25-45 ms after it was exposed, 60 times a
//! second; the controller acts every 1 ms. Each level (liquid, foam top) is
//! a Kalman filter over `[level, rate]` (fractions of the container height,
//! and per second):
//! - predicted every tick with an input: the flow the controller's own can
//!   model expects from the commanded tilt ([`ExpectedFlow`]), landing in
//!   the glass `fall_time_ms` later. It enters as a change of the level
//!   rate, `gain * (flow now - flow before)`, so the model says when the
//!   rate changes (the can tilted back, the flow starts) and the frames say
//!   how fast the level really rises. `gain` (level per ml) is the
//!   container's, which the controller does not know: it is learned online
//!   by least squares of the filtered rate on the landing flow, forgetting
//!   over `gain_memory_ms` of landing flow (a pause keeps it).
//! - corrected by each frame at its capture time: the filter's posterior
//!   lives at the newest capture, and a fixed history of the last ticks'
//!   inputs carries it forward to the next capture and to the present tick,
//!   so the measured latency (present tick - capture time, whatever it is
//!   for that frame) is undone exactly and a late frame is fused where it
//!   belongs in time, never as if it were new. Between captures the filter
//!   is linear; only the prediction to the present tick holds a falling
//!   liquid read (the liquid does not leave a glass during a pour).
//! - each frame's noise is learned from the reads: half a second's mean
//!   square second difference over 6, between the configured noise and
//!   `noise_max`, so a camera whose read flickers a pixel row is smoothed
//!   rather than followed (a filter told camera 1's noise re-anchored on
//!   each of camera 2's flickers and showed rates of -0.25 to +0.6 /s on a
//!   steady 0.1 /s rise, which sent the pour law's tilt to 90 degrees).
//! - its rate's process noise is larger while the model's flow lands than
//!   while none does: a level at rest is then smooth enough for the
//!   controller's "rise stopped" checks (under 0.2 %/s).
//!
//! Frames the old [`crate::LevelFilter`] refused are refused here the same
//! way: a liquid level further than [`OUTLIER_LEVEL`] (or 4 sigma of the
//! prediction, whichever is wider) below the prediction is a misread, above
//! it too unless [`OUTLIERS_BEFORE_RESTART`] agree (the level really is
//! there: the filter starts again from it). A jump inside that gate but
//! beyond 5 sigma (a head that collapsed in a frame) re-anchors the level
//! on the frame with an uncertain rate. Before the model's can has let
//! anything go, a level more than [`OUTLIER_LEVEL`] above the prediction is
//! never believed, however many frames agree (`FrameVerdict::BeforeFlow`:
//! the arm coming over the glass, its shadow); such a frame still shows
//! perception alive to the deadline watchdog, as nothing is at stake before
//! the can pours. Agreeing high reads restart the levels only on a clear
//! edge (perception's confidence at least `restart_confidence_min`), and a
//! frame after a gap longer than the history restarts them higher than
//! they were carried only on a clear edge too: the arm and the can over
//! the glass on cameras 2 and 3 read 0.1-0.9 with confidence 0.03-0.30 and
//! ended pours far short. Nor is a jump above the rim ever believed,
//! however clear (liquid spills there). Such a frame
//! (`FrameVerdict::Unsure`) keeps the deadline alive for `unsure_alive_ms`
//! after the last frame believed, while the levels run on the model and
//! the tilt holds. A perception restart ([`LevelEstimator::clear`]) starts
//! the levels again; the can model keeps its content (the can does not
//! refill). Anything not finite is refused,
//! and a state that stops being finite starts again.
//!
//! Nothing here allocates: every buffer is a fixed array, the matrices are
//! nalgebra's fixed-size ones.

use crate::can_model::CanModel;
use crate::level_filter::{HighOutliers, OUTLIER_LEVEL};
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};
use shared_types::NS_PER_MS;

/// Ticks of input history kept: the span from the newest capture to the
/// next one and on to the present, 1 ms apart. 512 ms covers the
/// controller's 150 ms perception deadline and the 150 ms fall with room to
/// spare; a longer gap starts the filter again from the next frame (unless
/// it is an unsure high read). Across a longer run of unsure frames the
/// levels are carried from the oldest tick kept, at the flow landing at the
/// capture before it.
pub const HISTORY_TICKS: usize = 512;

const NS_PER_S: f64 = 1e9;

/// A learned gain only counts once this much landing flow has been seen,
/// (ml/s)^2 summed over frames (about 10 frames at 10 ml/s): before, the
/// input is off and the filter is a plain constant-rate one.
const GAIN_MIN_EVIDENCE: f64 = 1000.0;

/// Less than this has left the model's can, ml: nothing has poured yet, so
/// the level cannot have risen (a full soda can first pours near 29 deg).
const NOTHING_POURED_ML: f64 = 0.5;
/// The rim, a fraction of the height: liquid never stands above it (it
/// spills), so a jump read there is something else in view, however
/// clearly seen (a container's geometry found wrong).
const RIM_LEVEL: f64 = 1.0;
/// Largest believable gain, level fraction per ml (0.02: a 50 ml glass).
const GAIN_MAX_PER_ML: f64 = 0.02;
/// Landing flow above this (ml/s) is a pour under way: the level's rate
/// changes at the flowing process noise (below it, at the still one: a drip
/// or the can's own drain time-constant tail).
const FLOWING_ML_S: f64 = 1.0;
/// Prior standard deviation of the rate of a level seen for the first time,
/// fraction/s (0.3: faster than the 20 %/s of an initial pour into a cup).
const FIRST_RATE_SD_PER_S: f64 = 0.3;
/// A level further than this many standard deviations from its prediction
/// (but inside the outlier gate) has jumped: the filter re-anchors on it.
const JUMP_SIGMAS: f64 = 5.0;
/// Perception's white noise is learned from the reads themselves: the
/// second difference of three reads in a row has 6 times its variance (a
/// steady rate and the slow part of the error cancel), averaged over about
/// this many frames (30: half a second at 60 Hz).
const NOISE_MEMORY_FRAMES: f64 = 30.0;
/// A second difference counts as at most this much, fraction (0.03: one
/// jump does not swamp the average).
const NOISE_STEP_MAX: f64 = 0.03;
/// An innovation further than this many standard deviations also counts as
/// an outlier (beyond the fixed [`OUTLIER_LEVEL`]): after a long gap the
/// prediction's own uncertainty widens the gate.
const GATE_SIGMAS: f64 = 4.0;

/// The estimator's figures. Each measured one comes from
/// `cargo run --release -p tests --example predict -- noise --seeds 1-2`:
/// twin pours of the whole population (coke, sprite, water in the cup, coke
/// in the bowl, perturbed) on tuning seeds 1-2 (below 1000; evaluation uses
/// 1000 and up), 24 pours, 16,000 frames and 270,000 ticks with the can
/// tilted. Measured again after a change of the figures, the pours (and so
/// the figures) move a little: the ranges below are over those runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// The excess over what the can keeps at its tilt drains with this time
    /// constant, ms (2000: of 500-2500 ms, the drain time whose flow best
    /// matches the simulated can's outflow after scaling, 17 % RMS; 1600
    /// ms 18 %, 1000 ms 25 %).
    pub drain_time_ms: u64,
    /// From leaving the lip to raising the level, ms (110: the lag that
    /// best correlates the model's flow, at the drain time above, with the
    /// true level rate; the stream falls ~10 cm in ~0.14 s, and the model's
    /// drain is itself a little late on the simulated can's).
    pub fall_time_ms: u64,
    /// Standard deviation of perception's liquid level, its white part,
    /// fraction of the height (0.0013: half the variance of the
    /// frame-to-frame change of its error against the truth while the can
    /// is tilted; 0.0013-0.0016 over the runs of the command. The slow
    /// part of that error, sd 0.008 about a mean of +0.005, up to 2 % under
    /// a head, is no noise a filter can remove).
    pub liquid_noise: f64,
    /// The same for the foam top, fraction (0.0012: 0.0011-0.0012).
    pub foam_noise: f64,
    /// The most perception's white noise is learned to be, sd fraction of
    /// the height (0.01: a read that flickers a percent from frame to
    /// frame still tells the level). The learned noise is half a second's
    /// mean square second difference of the reads over 6, never under
    /// `liquid_noise` (`foam_noise`): camera 2's read of water flickers a
    /// pixel row, about 0.4 %, where camera 1's is 0.13 %. 0: not learned.
    pub noise_max: f64,
    /// Process noise of the liquid's rate, a random walk, fraction/s per
    /// sqrt(s), while the model's flow lands (0.018: the true rate's change
    /// over a frame period that the model's change does not explain).
    pub liquid_rate_noise: f64,
    /// The same for the foam top (0.022: a head grows and collapses on its
    /// own).
    pub foam_rate_noise: f64,
    /// Process noise of the liquid's rate while no model flow lands,
    /// fraction/s per sqrt(s) (0.0027: 0.0027-0.0035; the real can's tail
    /// after the model's flow has stopped, drips, foam draining into the
    /// liquid).
    pub liquid_rate_noise_still: f64,
    /// The same for the foam top (0.0036: 0.0035-0.0043; a head collapsing
    /// over seconds).
    pub foam_rate_noise_still: f64,
    /// Memory of the learned gain (level per ml) while liquid lands, ms
    /// (2000: a bowl's gain falls as it widens, and the can model's error
    /// drifts over a pour; a judgement, not measured).
    pub gain_memory_ms: u64,
    /// The fastest the liquid level is believed to rise, fraction of the
    /// height per s (0.4: over three times the fastest the pour law asks,
    /// `rate_max_per_s` 0.12, and above the fastest rises of pour-sim's
    /// cup, about 0.25; a judgement). The stop's lookahead takes no faster
    /// rate: levels restarted on a wobbling false read (the arm over the
    /// glass) show wild rates that would end the pour far short.
    pub rise_rate_max_per_s: f64,
    /// The confidence a high outlier needs to count toward the agreeing
    /// outliers that restart the levels (0.5; 0: any, the rule before). The
    /// false high reads that ended pours early on tuning seeds (the arm and
    /// the can over the glass on cameras 2 and 3) came with 0.03-0.30, true
    /// reads of a dark drink or sprite with 1.0, true reads of water on
    /// camera 3 with 0.15-0.25: a level that jumps is believed on a clear
    /// edge only.
    pub restart_confidence_min: f64,
    /// How long after the last frame taken (or refused before the can
    /// poured) unsure high outliers (under `restart_confidence_min`) still
    /// show perception alive, ms (1000). The can holds its tilt meanwhile
    /// and the levels run on the can model, as between frames; after it,
    /// such frames age toward the deadline as any misread does. The false
    /// reads above lasted 0.1-1 s while the can poured.
    pub unsure_alive_ms: u64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            drain_time_ms: 2000,
            fall_time_ms: 110,
            liquid_noise: 0.0013,
            foam_noise: 0.0012,
            noise_max: 0.01,
            liquid_rate_noise: 0.018,
            foam_rate_noise: 0.022,
            liquid_rate_noise_still: 0.0027,
            foam_rate_noise_still: 0.0036,
            gain_memory_ms: 2000,
            rise_rate_max_per_s: 0.4,
            restart_confidence_min: 0.5,
            unsure_alive_ms: 1000,
        }
    }
}

impl EstimatorConfig {
    /// The liquid's rate noise (flowing, still).
    fn liquid_rate_noises(&self) -> (f64, f64) {
        (self.liquid_rate_noise, self.liquid_rate_noise_still)
    }

    /// The foam top's rate noise (flowing, still).
    fn foam_rate_noises(&self) -> (f64, f64) {
        (self.foam_rate_noise, self.foam_rate_noise_still)
    }
}

/// The flow the controller's can model expects at the commanded tilt: what
/// stands above the lip (the content less [`CanModel::retained_volume_ml`])
/// drains with a time constant. ml and ml/s, from a full can.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpectedFlow {
    can: CanModel,
    content_ml: f64,
    drain_time_s: f64,
    flow_ml_s: f64,
}

impl ExpectedFlow {
    /// A full `can` that drains over `drain_time_ms`.
    pub fn new(can: CanModel, drain_time_ms: u64) -> ExpectedFlow {
        ExpectedFlow {
            can,
            content_ml: can.fill_ml,
            drain_time_s: (drain_time_ms as f64 * 1e-3).max(1e-3),
            flow_ml_s: 0.0,
        }
    }

    /// A new, full can.
    pub fn refill(&mut self) {
        self.content_ml = self.can.fill_ml;
        self.flow_ml_s = 0.0;
    }

    /// Advances by `dt_s` at `tilt_rad`; returns the mean flow over it, ml/s.
    /// A tilt or step that is not finite pours nothing.
    pub fn step(&mut self, tilt_rad: f64, dt_s: f64) -> f64 {
        if !(tilt_rad.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            self.flow_ml_s = 0.0;
            return 0.0;
        }
        let excess = (self.content_ml - self.can.retained_volume_ml(tilt_rad)).max(0.0);
        // Exact for a constant tilt over the step: never more than stands
        // above the lip, whatever dt.
        let out = excess * (1.0 - (-dt_s / self.drain_time_s).exp());
        self.content_ml -= out;
        self.flow_ml_s = out / dt_s;
        self.flow_ml_s
    }

    /// The flow of the last step, ml/s.
    pub fn flow_ml_s(&self) -> f64 {
        self.flow_ml_s
    }

    /// What the model thinks is still in the can, ml.
    pub fn content_ml(&self) -> f64 {
        self.content_ml
    }

    /// What the model thinks has left the can since it was full, ml.
    pub fn poured_ml(&self) -> f64 {
        self.can.fill_ml - self.content_ml
    }
}

/// One tick of input history.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Tick {
    time_ns: u64,
    /// The model's flow landing in the glass at this tick (left the can
    /// `fall_time_ms` before), ml/s.
    landing_ml_s: f64,
}

/// The levels at the present tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelNow {
    /// Capture time of the newest frame taken in, robot clock, ns.
    pub capture_time_ns: u64,
    /// Liquid level at the present tick, fraction of container height.
    pub liquid_level: f64,
    /// Foam top at the present tick, never below the liquid.
    pub foam_top_level: f64,
    /// Liquid level rate at the present tick, fraction/s.
    pub rate_per_s: f64,
    /// Foam top rate at the present tick, fraction/s.
    pub foam_rate_per_s: f64,
    /// Filtered liquid level at the newest capture (no prediction).
    pub liquid_at_capture: f64,
    /// Frames taken in since the levels (re)started.
    pub samples: usize,
}

/// How a mean is carried forward.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Extrapolation {
    /// Between captures, inside the filter: linear, or a falling rate
    /// would no longer show in the level and drift unobserved.
    Filter,
    /// From the newest capture to the present tick, what the controller
    /// acts on: a liquid level is not extrapolated downward.
    ToPresent,
}

/// A Kalman filter over `[level, rate]` with the landing flow as input.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Channel {
    /// Posterior at the newest capture.
    x: Vector2<f64>,
    p: Matrix2<f64>,
    /// Predicted at the present tick.
    x_now: Vector2<f64>,
    /// Bounds of the measurement variance, fraction^2: the configured
    /// noise, and `noise_max` (see [`Channel::r`]).
    r_floor: f64,
    r_max: f64,
    /// The mean square second difference of the reads, and the last two
    /// reads it is taken over (oldest first).
    step2_mean: f64,
    last_reads: [Option<f64>; 2],
    /// Rate random-walk spectral density while the model's flow lands,
    /// and while none does, (fraction/s)^2/s.
    q_flowing: f64,
    q_still: f64,
    /// Learned level per ml, and its least-squares sums.
    gain_per_ml: f64,
    sum_rate_flow: f64,
    sum_flow_flow: f64,
    /// Only a rising level is extrapolated (the liquid never leaves the
    /// glass during a pour: a falling read is perception's, not the level's).
    rising_only: bool,
}

impl Channel {
    /// The liquid's channel: only a rising level is extrapolated.
    fn liquid(c: &EstimatorConfig) -> Channel {
        Channel::new(c.liquid_noise, c.noise_max, c.liquid_rate_noises(), true)
    }

    /// The foam top's channel.
    fn foam(c: &EstimatorConfig) -> Channel {
        Channel::new(c.foam_noise, c.noise_max, c.foam_rate_noises(), false)
    }

    fn new(noise: f64, noise_max: f64, rate_noise: (f64, f64), rising_only: bool) -> Channel {
        Channel {
            x: Vector2::zeros(),
            p: Matrix2::zeros(),
            x_now: Vector2::zeros(),
            r_floor: noise * noise,
            r_max: (noise_max * noise_max).max(noise * noise),
            step2_mean: 6.0 * noise * noise,
            last_reads: [None; 2],
            q_flowing: rate_noise.0 * rate_noise.0,
            q_still: rate_noise.1 * rate_noise.1,
            gain_per_ml: 0.0,
            sum_rate_flow: 0.0,
            sum_flow_flow: 0.0,
            rising_only,
        }
    }

    /// The first frame: the level as read, its rate unknown. What was
    /// learned of perception's noise stays (it is the camera's).
    fn start(&mut self, level: f64) {
        self.last_reads = [None, Some(level)];
        self.x = Vector2::new(level, 0.0);
        self.p = Matrix2::new(
            self.r(),
            0.0,
            0.0,
            FIRST_RATE_SD_PER_S * FIRST_RATE_SD_PER_S,
        );
        self.x_now = self.x;
    }

    /// The gain that applies: none before enough flow has been seen.
    fn gain(&self) -> f64 {
        if self.sum_flow_flow >= GAIN_MIN_EVIDENCE {
            self.gain_per_ml
        } else {
            0.0
        }
    }

    /// One piece of piecewise-constant propagation of a mean: the landing
    /// flow steps from `from_ml_s` to `to_ml_s`, then `dt_s` passes. The
    /// filter itself is linear (`Extrapolation::Filter`); only the
    /// prediction to the present tick reads a falling liquid as held.
    fn advance(
        &self,
        x: &mut Vector2<f64>,
        from_ml_s: f64,
        to_ml_s: f64,
        dt_s: f64,
        how: Extrapolation,
    ) {
        x[1] += self.gain() * (to_ml_s - from_ml_s);
        let rate = if self.rising_only && how == Extrapolation::ToPresent {
            x[1].max(0.0)
        } else {
            x[1]
        };
        x[0] += rate * dt_s;
    }

    /// Covariance over `dt_s` of the constant-rate model with a random-walk
    /// rate (the inputs do not change it), `flowing` or not.
    fn propagate_covariance(&mut self, dt_s: f64, flowing: bool) {
        let f = Matrix2::new(1.0, dt_s, 0.0, 1.0);
        let t = dt_s;
        let q = if flowing {
            self.q_flowing
        } else {
            self.q_still
        };
        let process = Matrix2::new(q * t * t * t / 3.0, q * t * t / 2.0, q * t * t / 2.0, q * t);
        self.p = f * self.p * f.transpose() + process;
    }

    /// Innovation and its variance for `level` against the prior.
    fn innovation(&self, level: f64) -> (f64, f64) {
        (level - self.x[0], self.p[(0, 0)] + self.r())
    }

    /// The Kalman update with `level` (the prior already at its capture).
    /// A jump the model cannot explain (a head that collapsed, a level
    /// seen again after a splash) re-anchors the level where it was seen,
    /// with its rate as uncertain as at the first frame; a filter would
    /// creep there over a second.
    fn correct(&mut self, level: f64) {
        self.learn_noise(level);
        let (nu, s) = self.innovation(level);
        if nu * nu > JUMP_SIGMAS * JUMP_SIGMAS * s {
            self.x[0] = level;
            self.p = Matrix2::new(
                self.r(),
                0.0,
                0.0,
                FIRST_RATE_SD_PER_S * FIRST_RATE_SD_PER_S,
            );
            return;
        }
        let k = Vector2::new(self.p[(0, 0)], self.p[(1, 0)]) / s;
        self.x += k * nu;
        // Joseph form: stays symmetric and positive under rounding.
        let i_kh = Matrix2::new(1.0 - k[0], 0.0, -k[1], 1.0);
        self.p = i_kh * self.p * i_kh.transpose() + k * k.transpose() * self.r();
    }

    /// Perception's white noise from the second difference of the reads
    /// taken (`NOISE_MEMORY_FRAMES`): a camera whose read flickers a pixel
    /// row from frame to frame is smoothed more, rather than re-anchored on
    /// each flicker with a rate from two frames.
    fn learn_noise(&mut self, level: f64) {
        if let [Some(a), Some(b)] = self.last_reads {
            let step2 = (level - 2.0 * b + a).clamp(-NOISE_STEP_MAX, NOISE_STEP_MAX);
            let keep = 1.0 - 1.0 / NOISE_MEMORY_FRAMES;
            self.step2_mean = keep * self.step2_mean + (1.0 - keep) * step2 * step2;
        }
        self.last_reads = [self.last_reads[1], Some(level)];
    }

    /// Measurement variance, fraction^2: the learned noise, within its
    /// bounds.
    fn r(&self) -> f64 {
        (self.step2_mean / 6.0).clamp(self.r_floor, self.r_max)
    }

    /// Least squares of the filtered rate on the landing flow, forgetting
    /// by `keep` per frame while liquid lands (a pause, such as the wait
    /// for a head, teaches nothing new and keeps what was learned).
    fn learn_gain(&mut self, landing_ml_s: f64, keep: f64) {
        if landing_ml_s < FLOWING_ML_S {
            return;
        }
        self.sum_rate_flow = keep * self.sum_rate_flow + self.x[1] * landing_ml_s;
        self.sum_flow_flow = keep * self.sum_flow_flow + landing_ml_s * landing_ml_s;
        if self.sum_flow_flow > 0.0 {
            self.gain_per_ml =
                (self.sum_rate_flow / self.sum_flow_flow).clamp(0.0, GAIN_MAX_PER_ML);
        }
    }

    fn finite(&self) -> bool {
        self.x
            .iter()
            .chain(self.p.iter())
            .chain(self.x_now.iter())
            .all(|v| v.is_finite())
            && self.gain_per_ml.is_finite()
    }
}

/// A posterior carried to a capture time.
#[derive(Debug, Clone, Copy)]
struct Prior {
    x: Vector2<f64>,
    p: Matrix2<f64>,
}

/// Both means carried from the newest capture, and what the inputs did.
#[derive(Debug, Clone, Copy)]
struct Carried {
    from_ns: u64,
    liquid: Vector2<f64>,
    foam: Vector2<f64>,
    /// Landing flow at the end, ml/s.
    landing_ml_s: f64,
    /// Liquid landed somewhere on the way.
    flowing: bool,
}

/// Whether a frame was taken in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameVerdict {
    /// Fused at its capture time.
    Taken,
    /// The first frame, or agreeing outliers believed: the levels started
    /// again from it.
    Restarted,
    /// Not newer than the newest one taken, by capture time.
    Old,
    /// A level that is not finite.
    NotFinite,
    /// Too far from the prediction: a misread.
    Outlier,
    /// A rise before the can has poured anything: not taken, but
    /// perception is alive (nothing is at stake before the can pours).
    BeforeFlow,
    /// A high outlier on a weak edge (confidence under
    /// `restart_confidence_min`) or above the rim, within `unsure_alive_ms`
    /// of the last frame taken (or refused before the can poured): not
    /// taken and never believed, but perception answered, so the deadline
    /// does not run out yet; the controller holds the tilt (not `fresh`)
    /// and the can pours on as between frames.
    Unsure,
}

impl FrameVerdict {
    /// The frame now counts.
    pub fn taken(self) -> bool {
        matches!(self, FrameVerdict::Taken | FrameVerdict::Restarted)
    }

    /// Perception answered in time: taken, refused only because the can
    /// has not poured yet, or unsure a while. Misreads while it pours are
    /// not.
    pub fn alive(self) -> bool {
        self.fresh() || self == FrameVerdict::Unsure
    }

    /// The levels may be acted on (the tilt may rise): taken, or refused
    /// only because the can has not poured yet. An unsure frame keeps the
    /// deadline alive but holds the tilt.
    pub fn fresh(self) -> bool {
        self.taken() || self == FrameVerdict::BeforeFlow
    }
}

/// Liquid and foam top between frames (module doc).
#[derive(Debug, Clone)]
pub struct LevelEstimator {
    config: EstimatorConfig,
    flow: ExpectedFlow,
    /// The ring of the last ticks' inputs; `newest` is the present tick.
    history: [Tick; HISTORY_TICKS],
    newest: usize,
    len: usize,
    /// The model's flow leaving the can at each tick of `history`, ml/s.
    model_flow: [f64; HISTORY_TICKS],
    liquid: Channel,
    foam: Channel,
    /// Capture time of the posterior and the landing flow there; `None`
    /// while no frame has been taken in since the (re)start.
    capture: Option<(u64, f64)>,
    /// Capture time of the newest frame taken, or refused only because the
    /// can had not poured: how long unsure reads have stood in for levels
    /// is counted from it.
    believed_ns: u64,
    samples: usize,
    /// High outliers refused in a row.
    high: HighOutliers,
}

impl LevelEstimator {
    /// An estimator with a full `can`, no frame yet.
    pub fn new(config: EstimatorConfig, can: CanModel) -> LevelEstimator {
        LevelEstimator {
            config,
            flow: ExpectedFlow::new(can, config.drain_time_ms),
            history: [Tick::default(); HISTORY_TICKS],
            newest: 0,
            len: 0,
            model_flow: [0.0; HISTORY_TICKS],
            liquid: Channel::liquid(&config),
            foam: Channel::foam(&config),
            capture: None,
            believed_ns: 0,
            samples: 0,
            high: HighOutliers::new(),
        }
    }

    /// A perception restart: the levels start again from the next frame.
    /// The can keeps what the model says is in it.
    pub fn clear(&mut self) {
        self.capture = None;
        self.samples = 0;
        self.high.clear();
        let c = self.config;
        let (gl, gf) = (self.liquid, self.foam);
        self.liquid = Channel::liquid(&c);
        self.foam = Channel::foam(&c);
        // The container and the can are the same: what was learned of the
        // gain still holds. A restarted perception's noise is learned again.
        for (new, old) in [(&mut self.liquid, gl), (&mut self.foam, gf)] {
            new.gain_per_ml = old.gain_per_ml;
            new.sum_rate_flow = old.sum_rate_flow;
            new.sum_flow_flow = old.sum_flow_flow;
        }
    }

    /// A new pour: a full can, and a container whose gain is to be
    /// learned again. The levels go on (perception saw the glass before).
    pub fn new_pour(&mut self) {
        self.flow.refill();
        for channel in [&mut self.liquid, &mut self.foam] {
            channel.gain_per_ml = 0.0;
            channel.sum_rate_flow = 0.0;
            channel.sum_flow_flow = 0.0;
        }
    }

    /// The present tick `now_ns` with the can commanded to `tilt_rad` over
    /// the last step: the model's flow, the history, the prediction.
    pub fn tick(&mut self, now_ns: u64, tilt_rad: f64) {
        let previous = (self.len > 0).then(|| self.history[self.newest]);
        if previous.is_some_and(|p| now_ns <= p.time_ns) {
            return;
        }
        let dt_s = previous.map_or(0.0, |p| (now_ns - p.time_ns) as f64 / NS_PER_S);
        let flow = if dt_s > 0.0 {
            self.flow.step(tilt_rad, dt_s)
        } else {
            0.0
        };
        let slot = if self.len == 0 {
            0
        } else {
            (self.newest + 1) % HISTORY_TICKS
        };
        self.history[slot] = Tick {
            time_ns: now_ns,
            landing_ml_s: 0.0,
        };
        self.model_flow[slot] = flow;
        self.newest = slot;
        self.len = (self.len + 1).min(HISTORY_TICKS);
        let landing =
            self.flow_left_at(now_ns.saturating_sub(self.config.fall_time_ms * NS_PER_MS));
        self.history[slot].landing_ml_s = landing;
        if let Some(p) = previous.filter(|_| self.capture.is_some()) {
            for channel in [&mut self.liquid, &mut self.foam] {
                let mut x = channel.x_now;
                channel.advance(
                    &mut x,
                    p.landing_ml_s,
                    landing,
                    dt_s,
                    Extrapolation::ToPresent,
                );
                channel.x_now = x;
            }
        }
        if !(self.liquid.finite() && self.foam.finite()) {
            self.clear();
        }
    }

    /// The model's flow at the newest tick at or before `time_ns`, ml/s
    /// (0 before the history).
    fn flow_left_at(&self, time_ns: u64) -> f64 {
        self.slot_at_or_before(time_ns)
            .map_or(0.0, |i| self.model_flow[i])
    }

    /// The history's newest slot at or before `time_ns` (times rise from
    /// the oldest slot to the newest: a binary search over the ring).
    fn slot_at_or_before(&self, time_ns: u64) -> Option<usize> {
        let slot = |back: usize| (self.newest + HISTORY_TICKS - back) % HISTORY_TICKS;
        if self.len == 0 || self.history[slot(self.len - 1)].time_ns > time_ns {
            return None;
        }
        // Invariant: slot(hi) is at or before time_ns; slot(lo) is after it
        // unless lo == hi.
        let (mut lo, mut hi) = (0, self.len - 1);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if self.history[slot(mid)].time_ns <= time_ns {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        Some(slot(hi))
    }

    /// A frame captured at `capture_time_ns` reading `liquid_level` and
    /// `foam_top_level` with perception's `confidence` (0..1), fused at its
    /// capture time (module doc).
    pub fn frame(
        &mut self,
        capture_time_ns: u64,
        liquid_level: f64,
        foam_top_level: f64,
        confidence: f64,
    ) -> FrameVerdict {
        if !(liquid_level.is_finite() && foam_top_level.is_finite()) {
            return FrameVerdict::NotFinite;
        }
        let foam_top_level = foam_top_level.max(liquid_level);
        let Some((last_capture, _)) = self.capture else {
            self.restart_at(capture_time_ns, liquid_level, foam_top_level);
            return FrameVerdict::Restarted;
        };
        if capture_time_ns <= last_capture {
            return FrameVerdict::Old;
        }
        let (prior_liquid, prior_foam, landing) = self.prior_at(capture_time_ns);
        let mut liquid_prior = self.liquid;
        liquid_prior.x = prior_liquid.x;
        liquid_prior.p = prior_liquid.p;
        let (nu, s) = liquid_prior.innovation(liquid_level);
        // A jump read on a weak edge is no evidence the level is there (the
        // arm or the can over the glass), nor one above the rim: it never
        // restarts the levels.
        let doubtful_jump = nu > OUTLIER_LEVEL
            && (confidence < self.config.restart_confidence_min || liquid_level > RIM_LEVEL);
        // Older than the history reaches: nothing to carry the state by
        // exactly, start again, unless on a doubtful jump above the levels
        // carried roughly.
        if self.oldest_time().is_none_or(|t| last_capture < t) {
            if doubtful_jump {
                return self.unsure(capture_time_ns);
            }
            self.restart_at(capture_time_ns, liquid_level, foam_top_level);
            return FrameVerdict::Restarted;
        }
        let gate = OUTLIER_LEVEL.max(GATE_SIGMAS * s.sqrt());
        if nu < -gate {
            // While pouring a level never drops: a low outlier is a misread,
            // however often it repeats.
            return FrameVerdict::Outlier;
        }
        // Before the model's can has let anything go, no liquid can have
        // arrived: a level more than `OUTLIER_LEVEL` above the prediction is
        // something else in view (the arm coming over the glass, its
        // shadow), however often it repeats, and however wide the gate.
        if nu > OUTLIER_LEVEL && self.flow.poured_ml() < NOTHING_POURED_ML {
            self.believed_ns = capture_time_ns;
            return FrameVerdict::BeforeFlow;
        }
        if nu > gate {
            if doubtful_jump {
                return self.unsure(capture_time_ns);
            }
            // Agreeing outliers restart the levels: the level really is
            // there.
            if !self.high.refuse(liquid_level) {
                return FrameVerdict::Outlier;
            }
            self.restart_at(capture_time_ns, liquid_level, foam_top_level);
            return FrameVerdict::Restarted;
        }
        self.high.clear();
        let dt_s = (capture_time_ns - last_capture) as f64 / NS_PER_S;
        let keep = (-dt_s / (self.config.gain_memory_ms.max(1) as f64 * 1e-3)).exp();
        for (channel, prior, level) in [
            (&mut self.liquid, prior_liquid, liquid_level),
            (&mut self.foam, prior_foam, foam_top_level),
        ] {
            channel.x = prior.x;
            channel.p = prior.p;
            channel.correct(level);
            channel.learn_gain(landing, keep);
        }
        self.capture = Some((capture_time_ns, landing));
        self.believed_ns = capture_time_ns;
        self.samples += 1;
        self.predict_now();
        FrameVerdict::Taken
    }

    /// A frame not believed (a weak edge, above the rim): perception alive
    /// while such frames have stood in for levels at most `unsure_alive_ms`.
    fn unsure(&self, capture_time_ns: u64) -> FrameVerdict {
        let unsure_ns = capture_time_ns.saturating_sub(self.believed_ns);
        if unsure_ns <= self.config.unsure_alive_ms * NS_PER_MS {
            FrameVerdict::Unsure
        } else {
            FrameVerdict::Outlier
        }
    }

    /// Starts both levels at this frame.
    fn restart_at(&mut self, capture_time_ns: u64, liquid_level: f64, foam_top_level: f64) {
        self.high.clear();
        self.liquid.start(liquid_level);
        self.foam.start(foam_top_level);
        let landing = self.landing_at(capture_time_ns);
        self.capture = Some((capture_time_ns, landing));
        self.believed_ns = capture_time_ns;
        self.samples = 1;
        self.predict_now();
    }

    fn oldest_time(&self) -> Option<u64> {
        (self.len > 0).then(|| {
            self.history[(self.newest + HISTORY_TICKS + 1 - self.len) % HISTORY_TICKS].time_ns
        })
    }

    /// The landing flow at the newest tick at or before `time_ns`.
    fn landing_at(&self, time_ns: u64) -> f64 {
        self.slot_at_or_before(time_ns)
            .map_or(0.0, |i| self.history[i].landing_ml_s)
    }

    /// Both posteriors (mean and covariance) carried from the newest
    /// capture to `time_ns` through the history, and the landing flow
    /// there: the prior a frame captured then is fused with.
    fn prior_at(&self, time_ns: u64) -> (Prior, Prior, f64) {
        let carried = self.carry(time_ns, Extrapolation::Filter);
        let span_s = time_ns.saturating_sub(carried.from_ns) as f64 / NS_PER_S;
        let mut l = self.liquid;
        let mut f = self.foam;
        l.propagate_covariance(span_s, carried.flowing);
        f.propagate_covariance(span_s, carried.flowing);
        (
            Prior {
                x: carried.liquid,
                p: l.p,
            },
            Prior {
                x: carried.foam,
                p: f.p,
            },
            carried.landing_ml_s,
        )
    }

    /// Both means carried from the newest capture to `to_ns` through the
    /// history's inputs (a capture between ticks, in real time: the rest at
    /// the last input).
    fn carry(&self, to_ns: u64, how: Extrapolation) -> Carried {
        let (from_ns, from_landing) = self.capture.unwrap_or((to_ns, 0.0));
        let mut c = Carried {
            from_ns,
            liquid: self.liquid.x,
            foam: self.foam.x,
            landing_ml_s: from_landing,
            flowing: from_landing >= FLOWING_ML_S,
        };
        let mut t = from_ns;
        self.walk(from_ns, to_ns, |tick| {
            let dt_s = (tick.time_ns - t) as f64 / NS_PER_S;
            let (from, to) = (c.landing_ml_s, tick.landing_ml_s);
            self.liquid.advance(&mut c.liquid, from, to, dt_s, how);
            self.foam.advance(&mut c.foam, from, to, dt_s, how);
            t = tick.time_ns;
            c.landing_ml_s = to;
            c.flowing |= to >= FLOWING_ML_S;
        });
        let rest_s = to_ns.saturating_sub(t) as f64 / NS_PER_S;
        let landing = c.landing_ml_s;
        self.liquid
            .advance(&mut c.liquid, landing, landing, rest_s, how);
        self.foam
            .advance(&mut c.foam, landing, landing, rest_s, how);
        c
    }

    /// Calls `each` for the history's ticks in `(from_ns, to_ns]`, oldest
    /// first.
    fn walk(&self, from_ns: u64, to_ns: u64, mut each: impl FnMut(Tick)) {
        // Ticks after from_ns: `back` of them, counted from the newest.
        let back = match self.slot_at_or_before(from_ns) {
            Some(i) => (self.newest + HISTORY_TICKS - i) % HISTORY_TICKS,
            None => self.len,
        };
        for b in (0..back).rev() {
            let tick = self.history[(self.newest + HISTORY_TICKS - b) % HISTORY_TICKS];
            if tick.time_ns > to_ns {
                break;
            }
            each(tick);
        }
    }

    /// Carries the posteriors from the capture to the present tick.
    fn predict_now(&mut self) {
        let Some(newest) = self.history.get(self.newest).filter(|_| self.len > 0) else {
            return;
        };
        let carried = self.carry(newest.time_ns, Extrapolation::ToPresent);
        self.liquid.x_now = carried.liquid;
        self.foam.x_now = carried.foam;
    }

    /// The levels at the present tick; `None` before the first frame (or
    /// since a restart).
    pub fn now(&self) -> Option<LevelNow> {
        let (capture_time_ns, _) = self.capture?;
        let liquid = self.liquid.x_now[0];
        Some(LevelNow {
            capture_time_ns,
            liquid_level: liquid,
            foam_top_level: self.foam.x_now[0].max(liquid),
            rate_per_s: self.liquid.x_now[1],
            foam_rate_per_s: self.foam.x_now[1],
            liquid_at_capture: self.liquid.x[0],
            samples: self.samples,
        })
    }

    /// What the can model says has left the can this pour, ml.
    pub fn model_poured_ml(&self) -> f64 {
        self.flow.poured_ml()
    }

    /// The can model's flow at the present tick, ml/s.
    pub fn expected_flow_ml_s(&self) -> f64 {
        self.flow.flow_ml_s()
    }

    /// The learned gain of the liquid, level fraction per ml (0 while too
    /// little flow was seen to learn it).
    pub fn liquid_gain_per_ml(&self) -> f64 {
        self.liquid.gain()
    }

    /// Standard deviation of the liquid level at the newest capture.
    pub fn liquid_sd(&self) -> f64 {
        self.liquid.p[(0, 0)].max(0.0).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = NS_PER_MS;
    const T0_NS: u64 = 5_000_000_000;
    const FRAME_PERIOD_NS: u64 = 16_700_000;
    const LATENCY_NS: u64 = 26 * MS;

    fn estimator() -> LevelEstimator {
        LevelEstimator::new(EstimatorConfig::default(), CanModel::SODA_355_ML)
    }

    /// Runs `seconds` of 1 ms ticks with the can upright (no model flow)
    /// and frames of `level(t)` every frame period, each handed over
    /// `LATENCY_NS` after its capture unless `drop(t)`; calls `each` with
    /// the estimator after every tick.
    fn run(
        e: &mut LevelEstimator,
        from_ns: u64,
        seconds: f64,
        level: impl Fn(u64) -> f64,
        drop: impl Fn(u64) -> bool,
        each: impl FnMut(u64, &LevelEstimator),
    ) {
        run_at_tilt(e, 0.0, from_ns, seconds, level, drop, each);
    }

    /// `run` with the can at `tilt_rad` (the model's can pours at a tilt
    /// past its lip).
    fn run_at_tilt(
        e: &mut LevelEstimator,
        tilt_rad: f64,
        from_ns: u64,
        seconds: f64,
        level: impl Fn(u64) -> f64,
        drop: impl Fn(u64) -> bool,
        mut each: impl FnMut(u64, &LevelEstimator),
    ) {
        let ticks = (seconds * 1000.0) as u64;
        let mut next_capture = from_ns;
        let mut pending: Vec<u64> = Vec::new();
        for k in 0..ticks {
            let now = from_ns + k * MS;
            e.tick(now, tilt_rad);
            if now >= next_capture {
                if !drop(now) {
                    pending.push(now);
                }
                next_capture += FRAME_PERIOD_NS;
            }
            while pending.first().is_some_and(|c| now >= c + LATENCY_NS) {
                let c = pending.remove(0);
                e.frame(c, level(c), level(c) + 0.05, 1.0);
            }
            each(now, e);
        }
    }

    fn ramp(t_ns: u64) -> f64 {
        0.1 + 0.08 * (t_ns - T0_NS) as f64 * 1e-9
    }

    #[test]
    fn level_estimator_tracks_a_ramp_with_latency_works() {
        let mut e = estimator();
        let mut worst = 0.0f64;
        run(
            &mut e,
            T0_NS,
            3.0,
            ramp,
            |_| false,
            |now, e| {
                if now >= T0_NS + 1_000 * MS {
                    let l = e.now().unwrap();
                    worst = worst.max((l.liquid_level - ramp(now)).abs());
                    assert!((l.rate_per_s - 0.08).abs() < 0.005, "{l:?}");
                    assert!((l.foam_top_level - l.liquid_level - 0.05).abs() < 0.002);
                }
            },
        );
        // Holding the last frame lags by at least the latency: 0.08/s * 26 ms.
        assert!(worst < 0.0005, "worst {worst}");
        assert!(worst < 0.08 * 0.026 / 4.0);
        assert!(e.now().unwrap().samples > 150);
    }

    /// The ramp with a read that flickers a pixel row (0.5 % up and down,
    /// frame by frame), as camera 2's read of water does; the rate's worst
    /// error over seconds 1-3, per second.
    fn worst_rate_error_on_a_flicker(config: EstimatorConfig) -> f64 {
        let mut e = LevelEstimator::new(config, CanModel::SODA_355_ML);
        let flicker = |t_ns: u64| {
            let frame = (t_ns - T0_NS) / FRAME_PERIOD_NS;
            let up = if frame.is_multiple_of(2) { 1.0 } else { -1.0 };
            ramp(t_ns) + 0.005 * up
        };
        // Tilted to 60 degrees: the model's can pours, and the level's rate
        // may change as fast as while a pour lands.
        let mut worst = 0.0f64;
        let tilt_rad = 60f64.to_radians();
        run_at_tilt(
            &mut e,
            tilt_rad,
            T0_NS,
            3.0,
            flicker,
            |_| false,
            |now, e| {
                if now >= T0_NS + 1_000 * MS {
                    let l = e.now().unwrap();
                    worst = worst.max((l.rate_per_s - 0.08).abs());
                }
            },
        );
        worst
    }

    #[test]
    fn level_estimator_learns_a_flickering_read_works() {
        let learned = worst_rate_error_on_a_flicker(EstimatorConfig::default());
        let fixed = worst_rate_error_on_a_flicker(EstimatorConfig {
            noise_max: 0.0,
            ..EstimatorConfig::default()
        });
        assert!(learned < 0.03, "learned {learned}");
        assert!(fixed > 2.0 * learned, "fixed {fixed}, learned {learned}");
    }

    /// An estimator that took 30 frames at 0.3, after which the can let a
    /// little go (about 1 ml in the model): from then on a level may rise.
    /// It, the present, and the last frame's capture time.
    fn poured_a_little_at_0_3() -> (LevelEstimator, u64, u64) {
        let mut e = estimator();
        e.tick(T0_NS, 0.0);
        let mut t = T0_NS;
        for _ in 0..30 {
            t += FRAME_PERIOD_NS;
            e.tick(t, 0.0);
            assert!(e.frame(t, 0.3, 0.3, 1.0).taken());
        }
        let last_taken_ns = t;
        for _ in 0..15 {
            t += MS;
            e.tick(t, 1.2);
        }
        (e, t, last_taken_ns)
    }

    #[test]
    fn level_estimator_rejects_an_outlier_works() {
        let (mut e, mut t, _) = poured_a_little_at_0_3();
        t += MS;
        e.tick(t, 0.0);
        assert!(e.flow.poured_ml() > NOTHING_POURED_ML);
        let before = e.now().unwrap();
        // One misread high, one low: refused, nothing changes.
        for misread in [0.4, 0.1] {
            t += FRAME_PERIOD_NS;
            e.tick(t, 0.0);
            assert_eq!(e.frame(t, misread, misread, 1.0), FrameVerdict::Outlier);
        }
        let after = e.now().unwrap();
        assert_eq!(after.liquid_at_capture, before.liquid_at_capture);
        assert!((after.liquid_level - 0.3).abs() < 1e-3, "{after:?}");
        // A frame not newer than the newest is old.
        assert_eq!(
            e.frame(t - FRAME_PERIOD_NS * 3, 0.3, 0.3, 1.0),
            FrameVerdict::Old
        );
        // High reads that agree (with each other, not with the first
        // misread) three in a row: the level really is there.
        let mut verdicts = Vec::new();
        for _ in 0..3 {
            t += FRAME_PERIOD_NS;
            e.tick(t, 0.0);
            verdicts.push(e.frame(t, 0.5, 0.5, 1.0));
        }
        assert_eq!(
            verdicts,
            [
                FrameVerdict::Outlier,
                FrameVerdict::Outlier,
                FrameVerdict::Restarted
            ]
        );
        assert_eq!(e.now().unwrap().liquid_level, 0.5);
    }

    /// High reads on a weak edge never restart the levels, however many
    /// agree (camera 3 reads the can over the glass at 0.86 with confidence
    /// 0.1): refused as `Unsure`, alive for `unsure_alive_ms` after the
    /// last frame taken, then as outliers. The same reads on a clear edge
    /// restart.
    #[test]
    fn level_estimator_never_restarts_on_a_weak_edge_works() {
        for (confidence, restarts) in [(0.1, false), (0.9, true)] {
            let (mut e, mut t, last_taken_ns) = poured_a_little_at_0_3();
            let mut verdicts = Vec::new();
            for _ in 0..80 {
                t += FRAME_PERIOD_NS;
                e.tick(t, 0.0);
                verdicts.push((t - last_taken_ns, e.frame(t, 0.86, 0.86, confidence)));
            }
            if restarts {
                assert!(verdicts.iter().any(|(_, v)| *v == FrameVerdict::Restarted));
                assert!(e.now().unwrap().liquid_level > 0.8);
                continue;
            }
            let alive_ns = EstimatorConfig::default().unsure_alive_ms * MS;
            assert!(verdicts
                .last()
                .is_some_and(|(since_ns, _)| *since_ns > alive_ns));
            for (since_ns, verdict) in verdicts {
                let expected = if since_ns <= alive_ns {
                    FrameVerdict::Unsure
                } else {
                    FrameVerdict::Outlier
                };
                assert_eq!(verdict, expected, "{since_ns} ns after the last taken");
                assert!(!verdict.taken());
            }
            assert!(e.now().unwrap().liquid_level < 0.35);
        }
    }

    /// A jump to above the rim never restarts the levels, however clearly
    /// seen and however many agree: liquid spills there, it does not stand.
    #[test]
    fn level_estimator_never_restarts_above_the_rim_works() {
        let (mut e, mut t, _) = poured_a_little_at_0_3();
        for _ in 0..80 {
            t += FRAME_PERIOD_NS;
            e.tick(t, 0.0);
            let verdict = e.frame(t, 1.03, 1.03, 1.0);
            assert!(!verdict.taken(), "{verdict:?}");
            assert_ne!(verdict, FrameVerdict::Restarted);
        }
        assert!(e.now().unwrap().liquid_level < 0.35);
    }

    /// Before the can has poured, high reads never restart the levels,
    /// however many agree (the arm coming over the glass): refused as
    /// `BeforeFlow`, which still shows perception alive.
    #[test]
    fn level_estimator_refuses_a_rise_before_the_can_pours_works() {
        let mut e = estimator();
        e.tick(T0_NS, 0.0);
        let mut t = T0_NS;
        for _ in 0..10 {
            t += FRAME_PERIOD_NS;
            e.tick(t, 0.0);
            assert!(e.frame(t, 0.0, 0.0, 1.0).taken());
        }
        for _ in 0..20 {
            t += FRAME_PERIOD_NS;
            e.tick(t, 0.3);
            let verdict = e.frame(t, 0.16, 0.16, 1.0);
            assert_eq!(verdict, FrameVerdict::BeforeFlow);
            assert!(verdict.alive() && !verdict.taken());
        }
        assert!(e.now().unwrap().liquid_level < 0.01);
    }

    #[test]
    fn level_estimator_recovers_after_a_gap_works() {
        let mut e = estimator();
        // A 120 ms gap (inside the perception deadline) at 1.5 s.
        let gap = |t: u64| (1_500 * MS..1_620 * MS).contains(&(t - T0_NS));
        let mut errors = Vec::new();
        run(&mut e, T0_NS, 3.0, ramp, gap, |now, e| {
            if now >= T0_NS + 1_000 * MS {
                errors.push((now, (e.now().unwrap().liquid_level - ramp(now)).abs()));
            }
        });
        // Through the gap the prediction carries on along the ramp.
        assert!(errors.iter().all(|&(_, err)| err < 0.002), "{errors:?}");
        assert!(errors.last().unwrap().1 < 0.0005);

        // A gap longer than the history: the filter starts again at the
        // next frame, whatever the level did meanwhile.
        let mut e = estimator();
        run(&mut e, T0_NS, 1.0, ramp, |_| false, |_, _| {});
        let resume_ns = T0_NS + 2_000 * MS;
        for k in 0..1000 {
            e.tick(T0_NS + 1_000 * MS + k * MS, 0.0);
        }
        e.tick(resume_ns, 0.0);
        assert_eq!(e.frame(resume_ns, 0.7, 0.7, 1.0), FrameVerdict::Restarted);
        let l = e.now().unwrap();
        assert_eq!((l.liquid_level, l.samples), (0.7, 1));
    }

    #[test]
    fn level_estimator_resets_on_perception_restart_works() {
        let mut e = estimator();
        run(&mut e, T0_NS, 1.0, ramp, |_| false, |_, _| {});
        assert!(e.now().unwrap().samples > 50);
        e.clear();
        assert_eq!(e.now(), None);
        let t = T0_NS + 1_000 * MS;
        e.tick(t, 0.0);
        // Any level: nothing is left to call it an outlier against.
        assert_eq!(e.frame(t, 0.05, 0.02, 1.0), FrameVerdict::Restarted);
        let l = e.now().unwrap();
        assert_eq!(l.samples, 1);
        assert_eq!(l.liquid_level, 0.05);
        // The foam top never below the liquid.
        assert_eq!(l.foam_top_level, 0.05);
        assert_eq!(l.rate_per_s, 0.0);
    }

    #[test]
    fn level_estimator_stays_finite_on_garbage_works() {
        // xorshift64*: no `rand` in the library's tests.
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            state.wrapping_mul(0x2545_F491_4F6C_DD1D)
        };
        let values = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -1e300,
            1e300,
            0.0,
            -0.5,
            0.3,
            1.4,
            f64::MIN_POSITIVE,
        ];
        let mut e = estimator();
        let mut t = T0_NS;
        for _ in 0..20_000 {
            let r = next();
            // Time mostly forward, sometimes back or far ahead.
            t = match r % 50 {
                0 => t.saturating_sub(r % (100 * MS)),
                1 => t + r % (2_000 * MS),
                _ => t + MS,
            };
            let tilt = values[(r >> 8) as usize % values.len()] * ((r >> 16) % 3) as f64;
            e.tick(t, tilt);
            if (r >> 20) % 8 == 0 {
                let capture = t.saturating_sub((r >> 24) % (600 * MS));
                let liquid = values[(r >> 32) as usize % values.len()];
                let foam = values[(r >> 40) as usize % values.len()];
                e.frame(capture, liquid, foam, 1.0);
            }
            if let Some(l) = e.now() {
                for v in [
                    l.liquid_level,
                    l.foam_top_level,
                    l.rate_per_s,
                    l.foam_rate_per_s,
                    l.liquid_at_capture,
                ] {
                    assert!(v.is_finite(), "{l:?}");
                }
            }
            assert!(e.expected_flow_ml_s().is_finite());
        }
    }

    #[test]
    fn expected_flow_starts_past_the_lip_works() {
        let can = CanModel::SODA_355_ML;
        let mut flow = ExpectedFlow::new(can, 1600);
        for _ in 0..1000 {
            assert_eq!(flow.step(20f64.to_radians(), 1e-3), 0.0);
        }
        let mut poured = 0.0;
        for _ in 0..5000 {
            poured += flow.step(55f64.to_radians(), 1e-3) * 1e-3;
        }
        // Most of the ~99 ml a 55 degree tilt lets out, after 3 drain times.
        assert!(poured > 90.0 && poured < can.poured_volume_ml(55f64.to_radians()));
        assert!((flow.content_ml() + poured - can.fill_ml).abs() < 1e-6);
        // Tilted back: the flow stops.
        assert_eq!(flow.step(30f64.to_radians(), 1e-3), 0.0);
        flow.refill();
        assert_eq!(flow.content_ml(), can.fill_ml);
    }

    #[test]
    fn level_estimator_input_leads_the_frames_works() {
        // Pours at a steady rate until the gain is learned, then the can
        // tilts back: the model's flow stops, and the estimator's rate falls
        // before any frame shows it (the frames still show the old rise).
        let mut e = estimator();
        let tilt = |t: u64| {
            if t < T0_NS + 4_000 * MS {
                60f64.to_radians()
            } else {
                0.0
            }
        };
        let mut t = T0_NS;
        let mut next_capture = T0_NS;
        let mut pending = Vec::new();
        let mut level_at = Vec::new();
        let mut level = 0.05;
        let mut rate_at_stop = None;
        for _ in 0..5_000 {
            e.tick(t, tilt(t));
            // The "true" level: the model's own landing flow at 1/400 per ml.
            level += e.history[e.newest].landing_ml_s / 400.0 * 1e-3;
            level_at.push((t, level));
            if t >= next_capture {
                pending.push((t, level));
                next_capture += FRAME_PERIOD_NS;
            }
            while pending.first().is_some_and(|&(c, _)| t >= c + LATENCY_NS) {
                let (c, l) = pending.remove(0);
                e.frame(c, l, l, 1.0);
            }
            if t == T0_NS + 4_000 * MS + 150 * MS {
                rate_at_stop = e.now().map(|l| l.rate_per_s);
            }
            t += MS;
        }
        let gain = e.liquid_gain_per_ml();
        assert!((gain - 1.0 / 400.0).abs() < 0.2 / 400.0, "{gain}");
        // 150 ms after the tilt back the landing flow has stopped; the
        // frames (26 ms old) still rise.
        let rate = rate_at_stop.unwrap();
        let before = level_at[3_900].1 - level_at[3_800].1;
        assert!(
            rate < 0.5 * before / 0.1,
            "rate {rate}, before {}",
            before / 0.1
        );
    }
}
