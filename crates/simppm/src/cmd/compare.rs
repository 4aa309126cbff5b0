//! `simppm compare`: an image against a reference.

use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub(crate) struct CompareArgs {
    /// The image (EXR).
    image: PathBuf,
    /// The reference (EXR of the same size).
    reference: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Write the per-pixel relative squared error: a .png as a heat map (log scale, 1e-5 black to
    /// 1e-1 white), an .exr as the values themselves.
    #[arg(long)]
    error_map: Option<PathBuf>,
}

pub(crate) fn compare(args: CompareArgs) -> Result<()> {
    if let Some(map) = &args.error_map {
        simppm::film::compare::ErrorMapFormat::of(map)?;
    }
    let (w, h, image) = simppm::io::image::read_exr(&args.image)?;
    let (rw, rh, reference) = simppm::io::image::read_exr(&args.reference)?;
    simppm::film::compare::check_pixels(&args.image, w, &image)?;
    simppm::film::compare::check_pixels(&args.reference, rw, &reference)?;
    if (w, h) != (rw, rh) {
        bail!(
            "{} is {w}x{h} but the reference {} is {rw}x{rh}",
            args.image.display(),
            args.reference.display()
        );
    }
    if let Some(map) = &args.error_map {
        for input in [&args.image, &args.reference] {
            if simppm::io::output::same_file(map, input) {
                bail!(
                    "--error-map {} would overwrite the input {}",
                    map.display(),
                    input.display()
                );
            }
        }
        simppm::film::compare::write_error_map(map, w, h, &image, &reference)?;
    }
    let e = simppm::film::compare::compare(&image, &reference);
    if args.json {
        say!(
            "{}",
            serde_json::json!({
                "image": args.image.display().to_string(),
                "reference": args.reference.display().to_string(),
                "pixels": e.pixels,
                "rel_mse": e.rel_mse,
                "rmse": e.rmse,
                "luminance_ratio": e.luminance_ratio,
                "worst_percent_share": e.worst_percent_share,
            })
        );
    } else {
        say!("rel MSE {:.4e}  (mean of (a-r)^2/(r^2+0.01))", e.rel_mse);
        say!("RMSE {:.4e}", e.rmse);
        say!("luminance ratio {:.4}", e.luminance_ratio);
        say!(
            "worst 1% of pixels hold {:.1}% of the rel MSE",
            100.0 * e.worst_percent_share
        );
    }
    Ok(())
}
