//! `cargo run --release -p tests --example predict -- MODE [--seeds A-B]`:
//! the between-frame level prediction, measured in the twin
//! (`tests::twin`, the cell's own schedule) over the population: coke,
//! sprite and water at 40/60/80 % in the cup and coke at 30/35/40 % in the
//! bowl, camera 1, each seed also drawing the perturbation.
//!
//! - `error` (default seeds 1000-1004, evaluation): p50/p99 of |level the
//!   controller would act on - the sim's true level| at every 1 ms tick of
//!   the pour (first tilt to upright), for holding the last estimate, the
//!   least-squares fit and the estimator, all three fed the same frames in
//!   the same pours; then the final level error and pour time of the
//!   population with the controller acting on the fit (before) and on the
//!   estimator (after).
//! - `noise` (default seeds 1-2, tuning: tune only on seeds below 1000):
//!   the figures the estimator's defaults come from.

use rt_control::level_estimator::ExpectedFlow;
use rt_control::{ControllerConfig, LevelSource};
use sim::camera::CameraConfig;
use std::ops::RangeInclusive;

/// (drink, container, target fraction) of the population.
const POPULATION: [(&str, &str, f64); 12] = [
    ("coke", "cup", 0.4),
    ("coke", "cup", 0.6),
    ("coke", "cup", 0.8),
    ("sprite", "cup", 0.4),
    ("sprite", "cup", 0.6),
    ("sprite", "cup", 0.8),
    ("water", "cup", 0.4),
    ("water", "cup", 0.6),
    ("water", "cup", 0.8),
    ("coke", "bowl", 0.30),
    ("coke", "bowl", 0.35),
    ("coke", "bowl", 0.40),
];

/// One tick of a twin pour, as the analyses need it.
#[derive(Debug, Clone, Copy)]
struct Row {
    /// The can is away from upright (first tilt to upright).
    pouring: bool,
    truth: f64,
    truth_foam: f64,
    sim_outflow_ml_s: f64,
    tilt_cmd_rad: f64,
    /// (liquid, foam top) by: the last estimate held, the fit, the estimator.
    hold: Option<(f64, f64)>,
    fit: Option<(f64, f64)>,
    estimated: Option<(f64, f64)>,
    /// The estimator's expected flow leaving the can, ml/s.
    model_flow_ml_s: f64,
    /// A new valid frame became usable at this tick: (capture tick, liquid,
    /// foam top).
    new_frame: Option<(usize, f64, f64)>,
}

struct Pour {
    rows: Vec<Row>,
    outcome: String,
    final_error: f64,
    pour_time_s: f64,
}

fn pour(
    (drink, container, target): (&str, &str, f64),
    seed: u64,
    config: ControllerConfig,
) -> Pour {
    let camera = CameraConfig::load("1").expect("camera 1");
    let mut rows = Vec::new();
    let mut newest_seq = None;
    let run =
        tests::twin::run_observed(drink, container, &camera, target, seed, seed, config, |v| {
            let now = v.time_ns;
            let new_frame = v
                .estimate
                .filter(|e| e.level_valid() && newest_seq.is_none_or(|s| e.frame_seq > s))
                .map(|e| {
                    newest_seq = Some(e.frame_seq);
                    (
                        (e.capture_time_ns / 1_000_000) as usize,
                        f64::from(e.liquid_level),
                        f64::from(e.foam_top_level.max(e.liquid_level)),
                    )
                });
            let status = &v.outputs.status;
            let hold = (status.estimate_age_ms < f32::MAX).then(|| {
                (
                    f64::from(status.liquid_level),
                    f64::from(status.foam_top_level.max(status.liquid_level)),
                )
            });
            let estimator = v.controller.level_estimator();
            rows.push(Row {
                pouring: v.controller.stage().tilting(),
                truth: v.world.level_fraction(),
                truth_foam: v.world.foam_top_fraction(),
                sim_outflow_ml_s: v.world.outflow_ml_s(),
                tilt_cmd_rad: v.outputs.tilt_cmd_rad,
                hold,
                fit: v
                    .controller
                    .level_fit()
                    .map(|f| (f.liquid_at(now), f.foam_top_at(now))),
                estimated: estimator.now().map(|l| (l.liquid_level, l.foam_top_level)),
                model_flow_ml_s: estimator.expected_flow_ml_s(),
                new_frame,
            });
        });
    Pour {
        rows,
        outcome: run.outcome,
        final_error: run.final_level - target,
        pour_time_s: run.pour_time_s,
    }
}

fn seeds(args: &[String], default: RangeInclusive<u64>) -> RangeInclusive<u64> {
    let Some(i) = args.iter().position(|a| a == "--seeds") else {
        return default;
    };
    let text = args.get(i + 1).expect("--seeds A-B");
    let (a, b) = text.split_once('-').unwrap_or((text, text));
    a.parse().expect("seed")..=b.parse().expect("seed")
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("noise") => noise(seeds(&args, 1..=2)),
        Some("error") | None => error(seeds(&args, 1000..=1004)),
        Some(flag) if flag.starts_with("--") => error(seeds(&args, 1000..=1004)),
        Some(other) => panic!("unknown mode {other}: error or noise"),
    }
}

fn percentile(values: &mut [f64], p: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    values[((p * values.len() as f64) as usize).min(values.len() - 1)]
}

/// Absolute errors of the three predictions, liquid and foam top, against
/// the truth at the tick, and against the frame later captured at that
/// tick (the prediction proper, without perception's own error).
#[derive(Default)]
struct Errors {
    against_truth: [[Vec<f64>; 2]; 3],
    against_frame: [[Vec<f64>; 2]; 3],
    perception: [Vec<f64>; 2],
}

impl Errors {
    fn add(&mut self, rows: &[Row]) {
        for row in rows.iter().filter(|r| r.pouring) {
            for (k, p) in [row.hold, row.fit, row.estimated].into_iter().enumerate() {
                if let Some((liquid, foam)) = p {
                    self.against_truth[k][0].push((liquid - row.truth).abs());
                    self.against_truth[k][1].push((foam - row.truth_foam).abs());
                }
            }
        }
        for row in rows {
            let Some((capture, liquid, foam)) = row.new_frame else {
                continue;
            };
            let Some(at) = rows.get(capture) else {
                continue;
            };
            if !at.pouring {
                continue;
            }
            // Rendered after the world's step at the capture tick.
            if let Some(truth) = rows.get(capture + 1) {
                self.perception[0].push((liquid - truth.truth).abs());
                self.perception[1].push((foam - truth.truth_foam).abs());
            }
            for (k, p) in [at.hold, at.fit, at.estimated].into_iter().enumerate() {
                if let Some((l, f)) = p {
                    self.against_frame[k][0].push((l - liquid).abs());
                    self.against_frame[k][1].push((f - foam).abs());
                }
            }
        }
    }

    fn print(&mut self, title: &str) {
        println!("\n{title}");
        println!("| level | prediction | vs truth p50 % | vs truth p99 % | vs next frame p50 % | vs next frame p99 % | ticks |");
        println!("|---|---|---|---|---|---|---|");
        for (channel, name) in ["liquid", "foam top"].iter().enumerate() {
            for (k, how) in ["hold last estimate", "least-squares fit", "estimator"]
                .iter()
                .enumerate()
            {
                let n = self.against_truth[k][channel].len();
                println!(
                    "| {name} | {how} | {:.3} | {:.3} | {:.3} | {:.3} | {n} |",
                    100.0 * percentile(&mut self.against_truth[k][channel], 0.5),
                    100.0 * percentile(&mut self.against_truth[k][channel], 0.99),
                    100.0 * percentile(&mut self.against_frame[k][channel], 0.5),
                    100.0 * percentile(&mut self.against_frame[k][channel], 0.99),
                );
            }
            println!(
                "| {name} | (perception at capture, no prediction) | {:.3} | {:.3} | | | {} |",
                100.0 * percentile(&mut self.perception[channel], 0.5),
                100.0 * percentile(&mut self.perception[channel], 0.99),
                self.perception[channel].len()
            );
        }
    }
}

fn error(seeds: RangeInclusive<u64>) {
    println!(
        "seeds {}-{} (perturbation drawn with each), camera 1",
        seeds.start(),
        seeds.end()
    );
    let mut tables = Vec::new();
    for (source, name) in [
        (LevelSource::Fit, "fit"),
        (LevelSource::Estimator, "estimator"),
    ] {
        let config = ControllerConfig {
            level_source: source,
            ..ControllerConfig::default()
        };
        let mut errors = Errors::default();
        let mut rows_out = Vec::new();
        for case in POPULATION {
            let mut finals = Vec::new();
            let mut times = Vec::new();
            let mut not_done = 0;
            for seed in seeds.clone() {
                let p = pour(case, seed, config);
                errors.add(&p.rows);
                // A pour that never started (perception saw no transparent
                // container: the bowl on some perturbed cameras) has no
                // final level to judge; it is counted apart.
                if p.outcome == "done" {
                    finals.push(p.final_error.abs());
                    times.push(p.pour_time_s);
                } else {
                    not_done += 1;
                }
                eprintln!(
                    "{name} {} {} {:.0} seed {seed}: {} error {:+.3} % pour {:.1} s",
                    case.0,
                    case.1,
                    case.2 * 100.0,
                    p.outcome,
                    p.final_error * 100.0,
                    p.pour_time_s
                );
            }
            rows_out.push((case, finals, times, not_done));
        }
        errors.print(&format!(
            "Prediction error, controller acting on the {name} (all three fed the same frames)"
        ));
        tables.push((name, rows_out));
    }
    println!("\nFinal level error (truth at Finished - target) and pour time, over the pours that ended done");
    println!("| drink | container | target % | fit: mean abs % | fit: worst % | fit: mean pour s | estimator: mean abs % | estimator: worst % | estimator: mean pour s | not done (fit/est) |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let (before, after) = (&tables[0].1, &tables[1].1);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let (mut not_done_before, mut not_done_after) = (0, 0);
    let mut all = [Vec::new(), Vec::new()];
    let mut all_times = [Vec::new(), Vec::new()];
    for (b, a) in before.iter().zip(after) {
        let ((drink, container, target), bf, bt, bn) = b;
        let (_, af, at, an) = a;
        println!(
            "| {drink} | {container} | {:.0} | {:.2} | {:.2} | {:.1} | {:.2} | {:.2} | {:.1} | {bn}/{an} |",
            target * 100.0,
            100.0 * mean(bf),
            100.0 * worst(bf),
            mean(bt),
            100.0 * mean(af),
            100.0 * worst(af),
            mean(at)
        );
        not_done_before += bn;
        not_done_after += an;
        all[0].extend(bf);
        all[1].extend(af);
        all_times[0].extend(bt);
        all_times[1].extend(at);
    }
    println!(
        "| all | | | {:.2} | {:.2} | {:.1} | {:.2} | {:.2} | {:.1} | {not_done_before}/{not_done_after} |",
        100.0 * mean(&all[0]),
        100.0 * worst(&all[0]),
        mean(&all_times[0]),
        100.0 * mean(&all[1]),
        100.0 * worst(&all[1]),
        mean(&all_times[1])
    );
}

/// Figures for the estimator, from tuning seeds.
fn noise(seeds: RangeInclusive<u64>) {
    let config = ControllerConfig::default();
    let e = config.estimator;
    let mut white = [Vec::new(), Vec::new()];
    let mut bias = [Vec::new(), Vec::new()];
    let drains_ms = [500u64, 1000, 1300, 1600, 2000, 2500];
    let mut drain_fit = vec![(0.0, 0.0, 0.0); drains_ms.len()];
    let lags_ms: Vec<usize> = (0..=300).step_by(10).collect();
    let mut lag_fit = vec![(0.0, 0.0, 0.0); lags_ms.len()];
    // Process noise: (sum of squares, count) of the true rate's change over
    // a frame not explained by the model, flowing / still, liquid / foam.
    let mut process = [[(0.0, 0usize); 2]; 2];
    for case in POPULATION {
        for seed in seeds.clone() {
            let p = pour(case, seed, config);
            let rows = &p.rows;
            // Perception's white noise: half the variance of the
            // frame-to-frame change of its error against the truth.
            let mut last: Option<[f64; 2]> = None;
            for row in rows {
                let Some((capture, liquid, foam)) = row.new_frame else {
                    continue;
                };
                let (Some(at), Some(truth)) = (rows.get(capture), rows.get(capture + 1)) else {
                    continue;
                };
                if !at.pouring {
                    last = None;
                    continue;
                }
                let err = [liquid - truth.truth, foam - truth.truth_foam];
                if let Some(prev) = last {
                    for c in 0..2 {
                        white[c].push((err[c] - prev[c]).powi(2) / 2.0);
                    }
                }
                for c in 0..2 {
                    bias[c].push(err[c]);
                }
                last = Some(err);
            }
            // Drain time: the model's flow against the simulated can's,
            // best scale, relative RMS residual over the pour.
            for (k, &drain) in drains_ms.iter().enumerate() {
                let mut flow = ExpectedFlow::new(config.can, drain);
                for row in rows {
                    let q = flow.step(row.tilt_cmd_rad, 1e-3);
                    if row.pouring {
                        let s = &mut drain_fit[k];
                        s.0 += q * row.sim_outflow_ml_s;
                        s.1 += q * q;
                        s.2 += row.sim_outflow_ml_s * row.sim_outflow_ml_s;
                    }
                }
            }
            // Fall time: the model's flow, delayed, against the true level
            // rate (over 40 ms).
            let rate = |i: usize| (rows[i + 20].truth - rows[i - 20].truth) / 0.040;
            for (k, &lag) in lags_ms.iter().enumerate() {
                for i in (lag + 20)..rows.len().saturating_sub(20) {
                    if rows[i].pouring {
                        let (r, q) = (rate(i), rows[i - lag].model_flow_ml_s);
                        let s = &mut lag_fit[k];
                        s.0 += r * q;
                        s.1 += q * q;
                        s.2 += r * r;
                    }
                }
            }
            // Process noise over frame periods (17 ticks).
            let t = 17usize;
            let fall = e.fall_time_ms as usize;
            let truth_rate = |i: usize, c: usize| {
                let v = |j: usize| {
                    if c == 0 {
                        rows[j].truth
                    } else {
                        rows[j].truth_foam
                    }
                };
                (v(i) - v(i - t)) / (t as f64 * 1e-3)
            };
            for (c, channel) in process.iter_mut().enumerate() {
                let mut pairs = Vec::new();
                for i in (2 * t + fall)..rows.len() {
                    if rows[i].pouring {
                        let dr = truth_rate(i, c) - truth_rate(i - t, c);
                        let landing = |j: usize| rows[j - fall].model_flow_ml_s;
                        let du = landing(i - t / 2) - landing(i - t - t / 2);
                        pairs.push((dr, du, landing(i) >= 1.0));
                    }
                }
                let g = pairs.iter().map(|p| p.0 * p.1).sum::<f64>()
                    / pairs.iter().map(|p| p.1 * p.1).sum::<f64>().max(1e-12);
                for (dr, du, flowing) in pairs {
                    let s = &mut channel[usize::from(!flowing)];
                    s.0 += (dr - g * du).powi(2);
                    s.1 += 1;
                }
            }
            eprintln!(
                "{} {} {} seed {seed}: {}",
                case.0, case.1, case.2, p.outcome
            );
        }
    }
    println!(
        "tuning seeds {}-{}, the population of `error`, frames and ticks while the can is tilted",
        seeds.start(),
        seeds.end()
    );
    for (c, name) in ["liquid", "foam top"].iter().enumerate() {
        let sd = (white[c].iter().sum::<f64>() / white[c].len().max(1) as f64).sqrt();
        let mean = bias[c].iter().sum::<f64>() / bias[c].len().max(1) as f64;
        let spread = (bias[c].iter().map(|b| (b - mean).powi(2)).sum::<f64>()
            / bias[c].len().max(1) as f64)
            .sqrt();
        println!(
            "{name}: perception white noise sd {sd:.4} (frames {}); its error's mean {mean:+.4}, sd {spread:.4}",
            white[c].len()
        );
        for (state, k) in [("flowing", 0), ("still", 1)] {
            let (sum, n) = process[c][k];
            let t_s = 17e-3;
            println!(
                "{name}: process noise ({state}) {:.4} fraction/s per sqrt(s) ({n} frame periods)",
                (sum / n.max(1) as f64 / t_s).sqrt()
            );
        }
    }
    for (k, &drain) in drains_ms.iter().enumerate() {
        let (xy, xx, yy) = drain_fit[k];
        let g = xy / xx.max(1e-12);
        let residual = ((yy - 2.0 * g * xy + g * g * xx) / yy.max(1e-12)).sqrt();
        println!("drain time {drain} ms: relative RMS residual {residual:.3} (scale {g:.2})");
    }
    let best = lags_ms
        .iter()
        .enumerate()
        .map(|(k, &lag)| {
            let (xy, xx, yy) = lag_fit[k];
            let g = xy / xx.max(1e-12);
            (
                ((yy - 2.0 * g * xy + g * g * xx) / yy.max(1e-12)).sqrt(),
                lag,
                g,
            )
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .expect("lags");
    println!(
        "fall time: best lag {} ms (relative RMS residual {:.3}, gain {:.5} per ml)",
        best.1, best.0, best.2
    );
}
