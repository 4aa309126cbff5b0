//! The renderer as a library: load a scene, render passes, write the image.
//!
//! `cargo run --release -p simppm --example render_passes -- [SCENE.toml|.obj] [PASSES] [OUT.exr]`
//! (without a scene, or with "": the embedded Cornell box).

use simppm::{BackendChoice, RenderSettings, Renderer, Scene};
use std::path::{Path, PathBuf};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let scene = match args.next().filter(|p| !p.is_empty()) {
        Some(path) => Scene::load(Path::new(&path))?,
        None => Scene::default_scene()?,
    };
    let passes: u32 = args.next().map_or(Ok(16), |n| n.parse())?;
    let out = PathBuf::from(args.next().unwrap_or_else(|| "example.exr".into()));

    let settings = RenderSettings {
        photons: 100_000,
        backend: BackendChoice::Auto, // Vulkan on a real GPU, else the CPU search
        ..RenderSettings::default()
    };
    let mut renderer = Renderer::new(&scene, settings)?;
    for _ in 0..passes {
        let report = renderer.render_pass()?;
        eprintln!("pass {}: {} photons stored", report.pass, report.photons);
    }
    // The EXR (linear radiance) and its sRGB preview beside it.
    let png = simppm::film::preview_path(&out);
    renderer.film().write(&out, Some(&png))?;
    println!("wrote {} and {} ({passes} passes)", out.display(), png.display());
    Ok(())
}
