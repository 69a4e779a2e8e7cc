//! The can, the gripper and the forearm as the camera sees them: simple
//! shaded solids (a cylinder can with a label band, a box gripper round
//! it, a cylinder forearm rising behind toward the robot), placed from the
//! arm's pose ([`ArmPose`]: joint 7's tilt and the wrist's pivot, the
//! sim's own), lit by the lamp, drawn over the frame in front of the
//! container, mirrored in the liquid's surface, and casting the shadow
//! [`super::lighting::TableShadow`] lays on the table.
//!
//! pour-sim moves joint 7 only; the carry that brings the can over the
//! container is not a motion of its own there. The render ties it to the
//! tilt: upright, the wrist is `CARRY_LIFT_M` above its pouring pose, out
//! of every camera's view, and it comes down as the can tips to
//! `CARRY_END_TILT_RAD`, before a full can pours (tested), so the arm
//! enters the view as the pour starts and leaves it as the can comes back
//! upright.

use super::geometry::{cross, dot, normalize, sub};
use super::lighting::Lighting;
use super::projection::Pinhole;
use super::scene::ArmPose;
use super::truth::Seen;

/// How far above its pouring pose the wrist waits with the can upright, m:
/// above the top of every camera's view (camera 2 sees to about 0.2 m over
/// the table at the container).
pub const CARRY_LIFT_M: f64 = 0.3;
/// Tilt at which the carry is over, rad (20 deg; a full soda can first
/// pours near 30 deg).
pub const CARRY_END_TILT_RAD: f64 = 0.35;
/// The gripper: its half sizes across the can (along the can's x), along
/// the wrist's axis (world y) and along the can's axis, m (*estimate*: a
/// 3D-printed jaw pair on a Franka Hand).
const GRIPPER_HALF_M: [f64; 3] = [0.024, 0.048, 0.030];
/// The forearm (the Panda's last links): radius and length, m.
const FOREARM_RADIUS_M: f64 = 0.045;
const FOREARM_LENGTH_M: f64 = 0.45;
/// The forearm's direction from the wrist: up and back toward the robot
/// standing behind the container.
const FOREARM_DIRECTION: [f64; 3] = [0.0, 0.45, 1.0];
/// Colours, RGB: brushed aluminium, a label band, the gripper's dark
/// plastic, the Panda's white.
const CAN_RGB: [f32; 3] = [178.0, 180.0, 186.0];
const GRIPPER_RGB: [f32; 3] = [58.0, 60.0, 64.0];
const FOREARM_RGB: [f32; 3] = [226.0, 226.0, 220.0];
/// Light on the arm that is not the lamp's (the room's), share.
const AMBIENT_SHARE: f32 = 0.45;

/// Which solid a ray met.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Part {
    Can,
    Label,
    Gripper,
    Forearm,
}

/// A finite cylinder: base centre, unit axis, length and radius.
#[derive(Debug, Clone, Copy)]
struct Cylinder {
    base: [f64; 3],
    axis: [f64; 3],
    length_m: f64,
    radius_m: f64,
}

/// A box: centre, unit axes, half sizes along them.
#[derive(Debug, Clone, Copy)]
struct Cuboid {
    centre: [f64; 3],
    axes: [[f64; 3]; 3],
    half_m: [f64; 3],
}

/// The three solids at one pose.
#[derive(Debug, Clone, Copy)]
pub(super) struct ArmSolids {
    can: Cylinder,
    gripper: Cuboid,
    forearm: Cylinder,
    /// The label band's colour (the drink's).
    label_rgb: [f32; 3],
    /// The tilt the solids are at, rad.
    tilt_rad: f64,
    /// Bounding spheres of the can, the gripper and the forearm: centre,
    /// radius squared.
    bounds: [([f64; 3], f64); 3],
}

/// Where a ray meets the arm: distance, unit normal, the solid and the
/// place along its axis (0-1, for the can's label).
#[derive(Debug, Clone, Copy)]
struct Hit {
    t: f64,
    normal: [f64; 3],
    part: Part,
    along: f64,
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl ArmSolids {
    /// The solids at `pose`, the can's label in `label_rgb`.
    pub(super) fn at(pose: &ArmPose, label_rgb: [u8; 3]) -> ArmSolids {
        let (s, c) = pose.tilt_rad.sin_cos();
        let lift = CARRY_LIFT_M * (1.0 - smoothstep(pose.tilt_rad.abs() / CARRY_END_TILT_RAD));
        let pivot = [pose.pivot_world_m[0], 0.0, pose.pivot_world_m[1] + lift];
        // The can frame in the world (World::can_to_world_m).
        let can_x = [c, 0.0, -s];
        let can_z = [s, 0.0, c];
        let to_world = |x: f64, z: f64| {
            let (dx, dz) = (x - pose.pivot_can_m[0], z - pose.pivot_can_m[1]);
            [0, 1, 2].map(|i| pivot[i] + dx * can_x[i] + dz * can_z[i])
        };
        let r = pose.can_radius_m;
        let gripper_centre = [pivot[0], r + GRIPPER_HALF_M[1] - 0.018, pivot[2]];
        let forearm_base = [
            pivot[0],
            gripper_centre[1] + GRIPPER_HALF_M[1] - 0.01,
            pivot[2],
        ];
        ArmSolids {
            can: Cylinder {
                base: to_world(0.0, 0.0),
                axis: can_z,
                length_m: pose.can_height_m,
                radius_m: r,
            },
            gripper: Cuboid {
                centre: gripper_centre,
                axes: [can_x, [0.0, 1.0, 0.0], can_z],
                half_m: GRIPPER_HALF_M,
            },
            forearm: Cylinder {
                base: forearm_base,
                axis: normalize(FOREARM_DIRECTION),
                length_m: FOREARM_LENGTH_M,
                radius_m: FOREARM_RADIUS_M,
            },
            label_rgb: label_rgb.map(|c| f32::from(c) * 0.8),
            tilt_rad: pose.tilt_rad,
            bounds: [([0.0; 3], 0.0); 3],
        }
        .bounded()
    }

    fn bounded(mut self) -> ArmSolids {
        let rod = |c: &Cylinder| {
            let centre = [0, 1, 2].map(|i| c.base[i] + 0.5 * c.length_m * c.axis[i]);
            let r = (0.25 * c.length_m * c.length_m + c.radius_m * c.radius_m).sqrt();
            (centre, r * r)
        };
        let g = &self.gripper;
        let half = g.half_m;
        self.bounds = [
            rod(&self.can),
            (
                g.centre,
                half[0] * half[0] + half[1] * half[1] + half[2] * half[2],
            ),
            rod(&self.forearm),
        ];
        self
    }

    fn first_hit(&self, o: [f64; 3], d: [f64; 3]) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut keep = |hit: Option<Hit>| {
            if let Some(h) = hit {
                if best.is_none_or(|b| h.t < b.t) {
                    best = Some(h);
                }
            }
        };
        // A ray that misses a solid's bounding sphere misses the solid.
        let near = |k: usize| {
            let (c, r2) = self.bounds[k];
            let w = sub(c, o);
            let along = dot(w, d);
            dot(w, w) - along * along <= r2
        };
        if near(0) {
            keep(self.can.hit(o, d, Part::Can));
        }
        if near(1) {
            keep(self.gripper.hit(o, d));
        }
        if near(2) {
            keep(self.forearm.hit(o, d, Part::Forearm));
        }
        best
    }

    /// How much of a lamp of radius `lamp_radius_m` at `t_max` m from `p`
    /// along unit `d` the arm hides, 0 to 1: each solid taken as a
    /// rounded rod (the gripper as one along the wrist's axis), its edge
    /// softened by the penumbra a lamp of that size casts.
    pub(super) fn occlusion(
        &self,
        p: [f64; 3],
        d: [f64; 3],
        t_max: f64,
        lamp_radius_m: f64,
    ) -> f64 {
        let g = &self.gripper;
        let gripper_base = [0, 1, 2].map(|i| g.centre[i] - g.half_m[1] * g.axes[1][i]);
        let rods = [
            (
                self.can.base,
                self.can.axis,
                self.can.length_m,
                self.can.radius_m,
            ),
            (
                gripper_base,
                g.axes[1],
                2.0 * g.half_m[1],
                g.half_m[0].max(g.half_m[2]),
            ),
            (
                self.forearm.base,
                self.forearm.axis,
                self.forearm.length_m,
                self.forearm.radius_m,
            ),
        ];
        rods.iter()
            .map(|&(base, axis, length, radius)| {
                let (dist, t) = ray_to_segment(p, d, t_max, base, axis, length);
                // The penumbra widens with the way from the solid to `p`.
                let soft = (lamp_radius_m * t / (t_max - t).max(1e-3)).max(0.002);
                smoothstep((radius + soft - dist) / (2.0 * soft))
            })
            .fold(0.0, f64::max)
    }

    /// The solid a ray from `o` along unit `d` meets and its colour there,
    /// lit by `lighting` at `lamp_now` of its nominal light, or `None` if
    /// it misses.
    fn sample(
        &self,
        o: [f64; 3],
        d: [f64; 3],
        lighting: &Lighting,
        lamp_now: f32,
    ) -> Option<(Part, [f32; 3])> {
        let hit = self.first_hit(o, d)?;
        let p = [0, 1, 2].map(|i| o[i] + hit.t * d[i]);
        let l = lighting.direction_to_lamp(p);
        let lambert = dot(hit.normal, l).max(0.0) as f32;
        let share = lighting.share() as f32;
        let lit = AMBIENT_SHARE + (1.0 - AMBIENT_SHARE) * share * 2.0 * lambert * lamp_now;
        let (rgb, shine) = match hit.part {
            Part::Can if (0.18..0.82).contains(&hit.along) => (self.label_rgb, 0.25),
            Part::Can | Part::Label => (CAN_RGB, 0.8),
            Part::Gripper => (GRIPPER_RGB, 0.1),
            Part::Forearm => (FOREARM_RGB, 0.2),
        };
        // A metal's highlight: the lamp mirrored in it.
        let dn = dot(d, hit.normal);
        let mirrored = [0, 1, 2].map(|i| d[i] - 2.0 * dn * hit.normal[i]);
        let spec = (dot(mirrored, l).max(0.0) as f32).powi(24) * shine * 255.0 * lamp_now;
        // The label's edge: a solid of its own for the blocks.
        let part = match hit.part {
            Part::Can if (0.18..0.82).contains(&hit.along) => Part::Label,
            other => other,
        };
        Some((part, rgb.map(|c| c * lit + spec)))
    }

    /// Every corner of the solids' bounding boxes, world m.
    pub(super) fn corners(&self) -> [[f64; 3]; 24] {
        let mut out = [[0.0; 3]; 24];
        let mut k = 0;
        for cyl in [&self.can, &self.forearm] {
            let (e1, e2) = perpendiculars(cyl.axis);
            for end in [0.0, cyl.length_m] {
                for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    out[k] = [0, 1, 2].map(|i| {
                        cyl.base[i] + end * cyl.axis[i] + cyl.radius_m * (a * e1[i] + b * e2[i])
                    });
                    k += 1;
                }
            }
        }
        let g = &self.gripper;
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    out[k] = [0, 1, 2].map(|i| {
                        g.centre[i]
                            + sx * g.half_m[0] * g.axes[0][i]
                            + sy * g.half_m[1] * g.axes[1][i]
                            + sz * g.half_m[2] * g.axes[2][i]
                    });
                    k += 1;
                }
            }
        }
        out
    }

    /// The image rectangle (columns, rows, end exclusive) the arm may cover,
    /// mirrored in a horizontal surface at `mirror_z_m` if given; `None`
    /// when it is wholly out of view.
    pub(super) fn screen_rect(
        &self,
        camera: &Pinhole,
        mirror_z_m: Option<f64>,
    ) -> Option<[usize; 4]> {
        let (w, h) = (camera.width_px as f64, camera.height_px as f64);
        let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for mut p in self.corners() {
            if let Some(z) = mirror_z_m {
                p[2] = 2.0 * z - p[2];
            }
            // A corner behind the camera: the whole width and height.
            let (u, v) = camera.project(p).unwrap_or((f64::NAN, f64::NAN));
            if !(u.is_finite() && v.is_finite()) {
                return Some([0, camera.width_px, 0, camera.height_px]);
            }
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        let clip = |x: f64, top: f64| x.clamp(0.0, top) as usize;
        let rect = [
            clip(u0.floor(), w),
            clip(u1.ceil() + 1.0, w),
            clip(v0.floor(), h),
            clip(v1.ceil() + 1.0, h),
        ];
        (rect[0] < rect[1] && rect[2] < rect[3]).then_some(rect)
    }
}

/// Side of the blocks the arm is traced in: a block whose four corners
/// show the same solid is filled between them, one whose corners all miss
/// is skipped, the rest are traced pixel by pixel.
const BLOCK_PX: usize = 4;

/// The arm drawn into the image's rectangle it may cover, once a frame:
/// its colour at unit gain where it is seen, or nothing. Straight, for the
/// frame; mirrored in the liquid's surface, for the cavity's shading.
pub(super) struct ArmLayer {
    /// Columns and rows covered (end exclusive); empty when out of view.
    pub(super) rect: [usize; 4],
    /// Colour per pixel of `rect`, row by row; `None` where the arm is not.
    rgb: Vec<Option<[f32; 3]>>,
    /// The corners' samples of the blocks.
    corners: Vec<Option<(Part, [f32; 3])>>,
    /// What the layer was last traced for: the tilt, the mirror's height
    /// and the lamp's light.
    traced_for: Option<(f64, f64, f32)>,
}

/// A layer is traced again when the tilt has moved by more than this, rad
/// (the can's far end moves by under half a pixel at 30 cm)...
const RETRACE_TILT_RAD: f64 = 0.0015;
/// ... or the mirror's height by more than this, m ...
const RETRACE_MIRROR_M: f64 = 0.0002;
/// ... or the lamp's light by more than this share.
const RETRACE_LAMP: f32 = 0.01;

impl ArmLayer {
    /// A layer for images of `width` x `height` px (allocated once).
    pub(super) fn new(width: usize, height: usize) -> ArmLayer {
        let nodes = (width / BLOCK_PX + 2) * (height / BLOCK_PX + 2);
        ArmLayer {
            rect: [0; 4],
            rgb: Vec::with_capacity(width * height),
            corners: Vec::with_capacity(nodes),
            traced_for: None,
        }
    }

    /// Traces `arm` as `camera` sees it, or its mirror image in a level
    /// surface at `mirror_z_m`, within the image rectangle `within`; keeps
    /// the last tracing while the arm, the mirror and the lamp have hardly
    /// moved. Does not allocate.
    pub(super) fn trace(
        &mut self,
        arm: &ArmSolids,
        camera: &Pinhole,
        lighting: &Lighting,
        lamp_now: f32,
        mirror_z_m: Option<f64>,
        within: [usize; 4],
    ) {
        let key = (arm.tilt_rad, mirror_z_m.unwrap_or(0.0), lamp_now);
        if let Some((tilt, z, lamp)) = self.traced_for {
            if (tilt - key.0).abs() < RETRACE_TILT_RAD
                && (z - key.1).abs() < RETRACE_MIRROR_M
                && (lamp - key.2).abs() < RETRACE_LAMP
            {
                return;
            }
        }
        self.traced_for = Some(key);
        self.rgb.clear();
        self.corners.clear();
        let Some(rect) = arm.screen_rect(camera, mirror_z_m) else {
            self.rect = [0; 4];
            return;
        };
        let rect = [
            rect[0].max(within[0]),
            rect[1].min(within[1]),
            rect[2].max(within[2]),
            rect[3].min(within[3]),
        ];
        if rect[0] >= rect[1] || rect[2] >= rect[3] {
            self.rect = [0; 4];
            return;
        }
        self.rect = rect;
        let [u0, u1, v0, v1] = rect;
        let mut eye = camera.position_m;
        if let Some(z) = mirror_z_m {
            eye[2] = 2.0 * z - eye[2];
        }
        let sample = |u: usize, v: usize| {
            let mut d = camera.ray(u as f64 + 0.5, v as f64 + 0.5);
            if mirror_z_m.is_some() {
                d[2] = -d[2];
            }
            arm.sample(eye, d, lighting, lamp_now)
        };
        let (cols, rows) = (
            (u1 - u0).div_ceil(BLOCK_PX) + 1,
            (v1 - v0).div_ceil(BLOCK_PX) + 1,
        );
        for j in 0..rows {
            for i in 0..cols {
                self.corners
                    .push(sample(u0 + i * BLOCK_PX, v0 + j * BLOCK_PX));
            }
        }
        self.rgb.resize((u1 - u0) * (v1 - v0), None);
        let w = u1 - u0;
        for j in 0..rows - 1 {
            for i in 0..cols - 1 {
                let c = [
                    self.corners[j * cols + i],
                    self.corners[j * cols + i + 1],
                    self.corners[(j + 1) * cols + i],
                    self.corners[(j + 1) * cols + i + 1],
                ];
                if c.iter().all(Option::is_none) {
                    continue;
                }
                let same = c
                    .iter()
                    .all(|x| x.is_some_and(|(p, _)| Some(p) == c[0].map(|(p, _)| p)));
                for dv in 0..BLOCK_PX {
                    let v = v0 + j * BLOCK_PX + dv;
                    if v >= v1 {
                        break;
                    }
                    for du in 0..BLOCK_PX {
                        let u = u0 + i * BLOCK_PX + du;
                        if u >= u1 {
                            break;
                        }
                        let value = match c {
                            [Some(a), Some(b), Some(cc), Some(d)] if same => {
                                let (fx, fy) =
                                    (du as f32 / BLOCK_PX as f32, dv as f32 / BLOCK_PX as f32);
                                Some([0, 1, 2].map(|k| {
                                    (a.1[k] * (1.0 - fx) + b.1[k] * fx) * (1.0 - fy)
                                        + (cc.1[k] * (1.0 - fx) + d.1[k] * fx) * fy
                                }))
                            }
                            _ => sample(u, v).map(|(_, rgb)| rgb),
                        };
                        self.rgb[(v - v0) * w + (u - u0)] = value;
                    }
                }
            }
        }
    }

    /// The layer's colour at pixel `(u, v)`, `None` where the arm is not.
    #[inline]
    pub(super) fn at(&self, u: usize, v: usize) -> Option<[f32; 3]> {
        let [u0, u1, v0, v1] = self.rect;
        if u < u0 || u >= u1 || v < v0 || v >= v1 {
            return None;
        }
        self.rgb[(v - v0) * (u1 - u0) + (u - u0)]
    }

    /// Lays the layer over `out` at the frame's `gain` with its `noise`,
    /// and marks it in `mask`.
    pub(super) fn draw(
        &self,
        width: usize,
        gain: f32,
        noise: &[i8],
        out: &mut [u8],
        mut mask: Option<&mut [u8]>,
    ) {
        let [u0, u1, v0, v1] = self.rect;
        for v in v0..v1 {
            for u in u0..u1 {
                let Some(rgb) = self.rgb[(v - v0) * (u1 - u0) + (u - u0)] else {
                    continue;
                };
                let i = v * width + u;
                for c in 0..3 {
                    let value = rgb[c] * gain + f32::from(noise[i * 3 + c]);
                    out[i * 3 + c] = value.clamp(0.0, 255.0) as u8;
                }
                if let Some(mask) = mask.as_deref_mut() {
                    mask[i] = Seen::Arm as u8;
                }
            }
        }
    }
}

/// The closest approach of the ray from `p` along unit `d` (within
/// `t_max`) to the segment from `base` along unit `axis` of `length`: the
/// distance and where along the ray, m.
fn ray_to_segment(
    p: [f64; 3],
    d: [f64; 3],
    t_max: f64,
    base: [f64; 3],
    axis: [f64; 3],
    length: f64,
) -> (f64, f64) {
    let w = sub(p, base);
    let b = dot(d, axis);
    let (dw, aw) = (dot(d, w), dot(axis, w));
    let denom = 1.0 - b * b;
    let s = if denom > 1e-9 {
        ((aw - b * dw) / denom).clamp(0.0, length)
    } else {
        0.0
    };
    let t = (s * b - dw).clamp(0.0, t_max);
    let s = (t * b + aw).clamp(0.0, length);
    let gap = [0, 1, 2].map(|i| p[i] + t * d[i] - base[i] - s * axis[i]);
    (dot(gap, gap).sqrt(), t)
}

/// Two unit vectors perpendicular to unit `a` and to each other.
fn perpendiculars(a: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let helper = if a[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let e1 = normalize(cross(a, helper));
    (e1, cross(a, e1))
}

impl Cylinder {
    fn hit(&self, o: [f64; 3], d: [f64; 3], part: Part) -> Option<Hit> {
        let rel = sub(o, self.base);
        let (oa, da) = (dot(rel, self.axis), dot(d, self.axis));
        let op = [0, 1, 2].map(|i| rel[i] - oa * self.axis[i]);
        let dp = [0, 1, 2].map(|i| d[i] - da * self.axis[i]);
        let a = dot(dp, dp);
        let b = 2.0 * dot(op, dp);
        let c = dot(op, op) - self.radius_m * self.radius_m;
        let mut best: Option<Hit> = None;
        if a > 1e-12 {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let t = (-b - disc.sqrt()) / (2.0 * a);
                let s = oa + t * da;
                if t > 1e-6 && (0.0..=self.length_m).contains(&s) {
                    let n = normalize([0, 1, 2].map(|i| op[i] + t * dp[i]));
                    best = Some(Hit {
                        t,
                        normal: n,
                        part,
                        along: s / self.length_m,
                    });
                }
            }
        }
        if da.abs() > 1e-12 {
            for (end, sign) in [(0.0, -1.0), (self.length_m, 1.0)] {
                let t = (end - oa) / da;
                if t <= 1e-6 || best.is_some_and(|h| h.t <= t) {
                    continue;
                }
                let q = [0, 1, 2].map(|i| op[i] + t * dp[i]);
                if dot(q, q) <= self.radius_m * self.radius_m {
                    best = Some(Hit {
                        t,
                        normal: self.axis.map(|x| x * sign),
                        part,
                        along: end / self.length_m,
                    });
                }
            }
        }
        best
    }
}

impl Cuboid {
    fn hit(&self, o: [f64; 3], d: [f64; 3]) -> Option<Hit> {
        let rel = sub(o, self.centre);
        let (mut t_near, mut t_far) = (f64::MIN, f64::MAX);
        let mut face = 0;
        let mut face_sign = 1.0;
        for k in 0..3 {
            let (ok, dk) = (dot(rel, self.axes[k]), dot(d, self.axes[k]));
            if dk.abs() < 1e-12 {
                if ok.abs() > self.half_m[k] {
                    return None;
                }
                continue;
            }
            let (mut t0, mut t1) = ((-self.half_m[k] - ok) / dk, (self.half_m[k] - ok) / dk);
            let mut sign = -1.0;
            if t0 > t1 {
                std::mem::swap(&mut t0, &mut t1);
                sign = 1.0;
            }
            if t0 > t_near {
                t_near = t0;
                face = k;
                face_sign = sign;
            }
            t_far = t_far.min(t1);
        }
        if t_near > t_far || t_near <= 1e-6 {
            return None;
        }
        Some(Hit {
            t: t_near,
            normal: self.axes[face].map(|x| x * face_sign),
            part: Part::Gripper,
            along: 0.0,
        })
    }
}
