//! Renders one still of the paper's cup to a PNG, to look at the camera:
//! `cargo run -p sim --example render_still -- OUT.png LIQUID_MM FOAM_MM`.

use sim::render::{CameraConfig, ContainerLook, Renderer, Scene, Stream};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = args.get(1).map_or("still.png", String::as_str);
    let liquid_mm: f64 = args.get(2).map_or(Ok(40.0), |s| s.parse())?;
    let foam_mm: f64 = args.get(3).map_or(Ok(liquid_mm), |s| s.parse())?;
    let look = ContainerLook {
        profile_m: vec![(0.0, 0.035), (0.0917, 0.035)],
        wall_m: 0.002,
        transparent: true,
        body_rgb: [0, 0, 0],
    };
    let config = CameraConfig::default();
    let mut renderer = Renderer::new(&config, Some(&look), 1);
    let scene = Scene {
        container_present: true,
        liquid_top_m: liquid_mm / 1000.0,
        foam_top_m: foam_mm / 1000.0,
        liquid_rgb: if args.get(4).is_some() {
            [150, 190, 215]
        } else {
            [60, 25, 15]
        },
        translucency: if args.get(4).is_some() { 0.97 } else { 0.05 },
        foam_rgb: [215, 195, 160],
        stream: Some(Stream {
            x_m: -0.01,
            y_m: 0.0,
            top_z_m: 0.15,
            bottom_z_m: liquid_mm / 1000.0,
            width_m: 0.004,
        }),
        exposure_gain: 1.0,
    };
    let mut frame = vec![0u8; renderer.frame_bytes()];
    renderer.render(&scene, &mut frame);
    let (w, h) = renderer.size();
    image::save_buffer(
        out,
        &frame,
        w as u32,
        h as u32,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(())
}
