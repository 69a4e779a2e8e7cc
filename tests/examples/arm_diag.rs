use perception::{Estimator, Rgb8};
use sim::can::CanGeometry;
use sim::container::Container;
use sim::drink::Drink;
use sim::render::{container_look, ArmPose, CameraConfig, Renderer, Scene};
use sim::world::PourPose;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let cam = &a[1];
    let drink = Drink::load(&a[2]).unwrap();
    let tilt: f64 = a[3].parse().unwrap();
    let c = Container::load("cup").unwrap().unwrap();
    let look = container_look(&c);
    let camera = CameraConfig::load(cam).unwrap();
    let mut r = Renderer::new(&camera, Some(&look), 3);
    let mut f = vec![0u8; r.frame_bytes()];
    let (w, h) = r.size();
    let mut est = Estimator::new();
    for s in 0..6 {
        r.render(&Scene::of_drink(&drink, 0.0, 0.0, None), &mut f);
        est.estimate(&Rgb8::new(w, h, &f).unwrap(), s, 0);
    }
    let pose = PourPose::default();
    let can = CanGeometry::soda_can();
    let lv: f64 = std::env::var("LV")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.5)
        * c.inner_height_m();
    let scene = Scene {
        arm: Some(ArmPose {
            tilt_rad: tilt.to_radians(),
            pivot_world_m: pose.pivot_world_m,
            pivot_can_m: pose.pivot_can_m,
            can_radius_m: can.radius_m,
            can_height_m: can.height_m,
        }),
        ..Scene::of_drink(&drink, lv, lv, None)
    };
    r.skip_frames(45);
    r.render(&scene, &mut f);
    let e = est.estimate(&Rgb8::new(w, h, &f).unwrap(), 10, 0);
    println!("{:?}", e);
    image::RgbImage::from_raw(w as u32, h as u32, f)
        .unwrap()
        .save(&a[4])
        .unwrap();
}
