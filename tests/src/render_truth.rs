//! Perception against render truth: one drink in one container before one
//! camera, all three drawn under one perturbation seed (the camera's pose,
//! light and lens, the container's shape and look), rendered empty, then
//! filled step by step with and without foam and a stream, the arm over
//! the container (its shadow on the table, its image in the glass), and
//! read by
//! perception's [`Estimator`] as the cell reads a frame. The errors are
//! % of the container's height against where the renderer put the
//! surface ([`Renderer::truth`]); frames past the goals can be saved as
//! PNGs. `examples/perception_truth.rs` runs it over a population and
//! prints BENCHMARKS.md's table.

use std::path::{Path, PathBuf};

use perception::{Estimator, Rgb8};
use sim::can::CanGeometry;
use sim::container::Container;
use sim::drink::Drink;
use sim::perturb::Perturbation;
use sim::render::{container_look, ArmPose, CameraConfig, Renderer, Scene, Stream};
use sim::world::PourPose;

/// The goal on a liquid level read, % of the height (issue 8).
pub const LIQUID_GOAL_PCT: f64 = 1.0;
/// The goal on a foam top read, % of the height (issue 8).
pub const FOAM_GOAL_PCT: f64 = 2.0;
/// The goal on the level read in the empty container, % of the height.
pub const EMPTY_GOAL_PCT: f64 = 1.0;

/// Frames of the empty container perception takes its reference from
/// (what the cell shows before the pour).
const REFERENCE_FRAMES: u64 = 6;
/// Frames of the empty container read after the reference.
const EMPTY_FRAMES: u64 = 3;
/// Frames between two fill heights (0.75 s at 60 Hz), so the exposure
/// drifts between them as it does in a pour.
const FRAMES_BETWEEN: u64 = 45;
/// Fill heights, % of the height (a can fills the bowl to about 55 %).
const LEVELS_PCT: [f64; 9] = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0];

/// The can's tilt while the container holds `level_pct`, rad: a pour
/// starts near 55 deg and tips on to about 105 deg as the can empties
/// (the pours' tilt histories), so the arm is in view in every fill frame.
fn pour_tilt_rad(level_pct: f64) -> f64 {
    (55.0 + 0.5 * level_pct).to_radians()
}

/// The arm at `tilt_rad` in the nominal grasp, and the can's lip in the
/// world (x, z), m, where its stream starts.
fn arm_at(tilt_rad: f64) -> (ArmPose, [f64; 2]) {
    let (lip_x, lip_z) = CanGeometry::soda_can().lip_can_m();
    let lip = PourPose::default().can_to_world_m(tilt_rad, [lip_x, 0.0, lip_z]);
    (ArmPose::nominal(tilt_rad), [lip[0], lip[2]])
}

/// One case: which drink, container and camera, under which seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub drink: String,
    pub container: String,
    pub camera: String,
    /// Perturbation seed of the camera and container, and the noise seed.
    pub seed: u64,
    /// The world before issue 8: the camera's pose, light and noise drawn
    /// under the seed (the same draws), but the ideal lens, the nominal
    /// perception latency and the nominal container; and no arm in view.
    pub old_world: bool,
}

/// What one case gave: errors per frame, % of the container's height.
#[derive(Debug, Clone, Default)]
pub struct CaseErrors {
    /// Every valid frame's liquid read: the level rendered, whether a head
    /// stood on it, and read less truth (signed). The liquid's errors below
    /// are taken from these.
    pub liquid_reads: Vec<LevelRead>,
    /// |foam top error|, only frames with foam on the liquid.
    pub foam_pct: Vec<f64>,
    /// The level read in the empty container (truth 0).
    pub empty_pct: Vec<f64>,
    /// Frames with a container and liquid that gave no valid level.
    pub invalid: usize,
    /// Frames past a goal (or invalid), one line each.
    pub failures: Vec<String>,
}

/// One valid frame's liquid read against the level rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelRead {
    /// The level rendered, % of the height.
    pub level_pct: f64,
    /// A head stood on the liquid.
    pub under_head: bool,
    /// Read less truth, % of the height.
    pub error_pct: f64,
}

impl CaseErrors {
    /// Adds `other`'s frames to these (a table row from its cases, the
    /// whole table from its rows).
    pub fn absorb(&mut self, other: &CaseErrors) {
        self.liquid_reads.extend(&other.liquid_reads);
        self.foam_pct.extend(&other.foam_pct);
        self.empty_pct.extend(&other.empty_pct);
        self.invalid += other.invalid;
        self.failures.extend(other.failures.iter().cloned());
    }

    /// |liquid error| of every valid frame.
    pub fn liquid_pct(&self) -> Vec<f64> {
        self.liquid_reads
            .iter()
            .map(|r| r.error_pct.abs())
            .collect()
    }

    /// |liquid error| on the frames without foam (where the liquid's own
    /// surface shows: under a thin head perception reports the head's top
    /// for both).
    pub fn clear_liquid_pct(&self) -> Vec<f64> {
        self.clear_reads().map(|r| r.error_pct.abs()).collect()
    }

    /// Read less truth (signed) on the frames without foam: perception's
    /// bias where the liquid's surface itself is seen.
    pub fn liquid_bias_pct(&self) -> Vec<f64> {
        self.clear_reads().map(|r| r.error_pct).collect()
    }

    fn clear_reads(&self) -> impl Iterator<Item = &LevelRead> {
        self.liquid_reads.iter().filter(|r| !r.under_head)
    }
}

/// Runs `case`; frames past a goal go to `failures_dir` when given.
pub fn run_case(case: &Case, failures_dir: Option<&Path>) -> Result<CaseErrors, String> {
    let drink = Drink::load(&case.drink).map_err(|e| e.to_string())?;
    let perturbation = Perturbation::draw(case.seed);
    let nominal = Container::load(&case.container)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("{} is no container", case.container))?;
    let container = if case.old_world {
        nominal
    } else {
        nominal.perturbed(&perturbation)
    };
    if !container.transparent() {
        return Err(format!("{} is opaque: nothing to read", case.container));
    }
    let nominal_camera = CameraConfig::load(&case.camera).map_err(|e| e.to_string())?;
    let mut camera = nominal_camera.perturbed(case.seed);
    if case.old_world {
        camera.lens = nominal_camera.lens.clone();
        camera.timing = nominal_camera.timing.clone();
    }
    let look = container_look(&container);
    let height_m = container.inner_height_m();
    let mut renderer = Renderer::new(&camera, Some(&look), case.seed);
    let (w, h) = renderer.size();
    let mut frame = vec![0u8; renderer.frame_bytes()];
    // Told the camera's reported (nominal) focal length and the image
    // centre, as pour-sim's frame header tells perception.
    let mut estimator = Estimator::new().with_intrinsics(perception::Intrinsics {
        focal_px: camera.image.focal_px as f32,
        cx_px: w as f32 / 2.0,
        cy_px: h as f32 / 2.0,
    });
    let mut out = CaseErrors::default();
    let mut seq = 0u64;
    let empty = Scene::of_drink(&drink, 0.0, 0.0, None);
    for _ in 0..REFERENCE_FRAMES + EMPTY_FRAMES {
        renderer.render(&empty, &mut frame);
        let e = estimator.estimate(&rgb(w, h, &frame)?, seq, 0);
        seq += 1;
        if seq > REFERENCE_FRAMES {
            let error = if e.level_valid() {
                100.0 * f64::from(e.liquid_level).abs()
            } else {
                f64::NAN
            };
            if error.is_nan() || error > EMPTY_GOAL_PCT {
                out.failures.push(save(
                    failures_dir,
                    case,
                    &format!("empty{seq}"),
                    &frame,
                    (w, h),
                    &format!(
                        "empty: read {:.2} % valid {}",
                        100.0 * e.liquid_level,
                        e.level_valid()
                    ),
                ));
            }
            if error.is_nan() {
                out.invalid += 1;
            } else {
                out.empty_pct.push(error);
            }
        }
    }
    let foams = foam_layers_mm(&drink);
    for (k, &level_pct) in LEVELS_PCT.iter().enumerate() {
        renderer.skip_frames(FRAMES_BETWEEN);
        let liquid_m = height_m * level_pct / 100.0;
        if container.volume_ml_at_height(liquid_m) > 355.0 {
            // More than one can holds.
            break;
        }
        let foam_m = (liquid_m + foams[k % foams.len()] * 1e-3).min(height_m);
        // The can over the container, tipped as far as a pour has it at
        // this level, and its stream on every other level.
        let (arm, lip_m) = arm_at(pour_tilt_rad(level_pct));
        let stream = (k % 2 == 1).then_some(Stream {
            x_m: if case.old_world { -0.01 } else { lip_m[0] },
            y_m: 0.0,
            top_z_m: if case.old_world {
                height_m + 0.06
            } else {
                lip_m[1].max(foam_m)
            },
            bottom_z_m: foam_m,
            width_m: 0.004,
        });
        let mut scene = Scene::of_drink(&drink, liquid_m, foam_m, stream);
        if !case.old_world {
            scene.arm = Some(arm);
        }
        renderer.render(&scene, &mut frame);
        let Some(truth) = renderer.truth(&scene) else {
            return Err("the renderer has no truth for a present container".into());
        };
        let e = estimator.estimate(&rgb(w, h, &frame)?, seq, 0);
        seq += 1;
        let label = format!("level{level_pct:.0}");
        let said = format!(
            "truth liquid {:.2} % foam {:.2} %, read {:.2} % / {:.2} % valid {}",
            100.0 * truth.liquid_level,
            100.0 * truth.foam_top_level,
            100.0 * e.liquid_level,
            100.0 * e.foam_top_level,
            e.level_valid()
        );
        if !e.level_valid() {
            out.invalid += 1;
            out.failures
                .push(save(failures_dir, case, &label, &frame, (w, h), &said));
            continue;
        }
        let error_pct = 100.0 * (f64::from(e.liquid_level) - truth.liquid_level);
        let liquid = error_pct.abs();
        let has_foam = truth.foam_top_level > truth.liquid_level + 1e-6;
        out.liquid_reads.push(LevelRead {
            level_pct,
            under_head: has_foam,
            error_pct,
        });
        let foam = 100.0 * (f64::from(e.foam_top_level) - truth.foam_top_level).abs();
        if has_foam {
            out.foam_pct.push(foam);
        }
        if liquid > LIQUID_GOAL_PCT || (has_foam && foam > FOAM_GOAL_PCT) {
            out.failures
                .push(save(failures_dir, case, &label, &frame, (w, h), &said));
        }
    }
    Ok(out)
}

/// Foam layers put on the liquid in turn, mm: none on a still drink, a
/// soda's thin head and a beer's thick one (the heads the pours show).
fn foam_layers_mm(drink: &Drink) -> Vec<f64> {
    let per_ml = drink.foam_per_ml.nominal;
    if per_ml <= 0.0 {
        vec![0.0]
    } else if per_ml < 0.5 {
        vec![0.0, 3.0, 8.0]
    } else {
        vec![0.0, 8.0, 20.0]
    }
}

fn rgb<'a>(w: usize, h: usize, frame: &'a [u8]) -> Result<Rgb8<'a>, String> {
    Rgb8::new(w, h, frame).ok_or_else(|| "frame of the wrong size".to_string())
}

/// Saves `frame` as `DIR/CONTAINER-DRINK-camCAMERA-seedSEED-LABEL.png`
/// when a folder is given; returns the failure's line.
fn save(
    dir: Option<&Path>,
    case: &Case,
    label: &str,
    frame: &[u8],
    (w, h): (usize, usize),
    said: &str,
) -> String {
    let name = format!(
        "{}-{}-cam{}-seed{}-{label}.png",
        case.container, case.drink, case.camera, case.seed
    );
    let mut line = format!("{name}: {said}");
    if let Some(dir) = dir {
        let path: PathBuf = dir.join(&name);
        let saved = std::fs::create_dir_all(dir)
            .map_err(|e| e.to_string())
            .and_then(|()| {
                image::save_buffer(&path, frame, w as u32, h as u32, image::ColorType::Rgb8)
                    .map_err(|e| e.to_string())
            });
        if let Err(e) = saved {
            line.push_str(&format!(" (not saved: {e})"));
        }
    }
    line
}

/// Percentile `q` (0..1) of `values`, nearest rank (NaN when empty).
pub fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}
