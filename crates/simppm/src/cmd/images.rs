//! `simppm compare` and `simppm merge`: images against references, and render states of
//! pass ranges summed into one image.

use crate::*;

pub(crate) fn compare(args: CompareArgs) -> Result<()> {
    let (w, h, image) = simppm::io::image::read_exr(&args.image)?;
    let (rw, rh, reference) = simppm::io::image::read_exr(&args.reference)?;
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
        println!(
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
        println!("rel MSE {:.4e}  (mean of (a-r)^2/(r^2+0.01))", e.rel_mse);
        println!("RMSE {:.4e}", e.rmse);
        println!("luminance ratio {:.4}", e.luminance_ratio);
        println!(
            "worst 1% of pixels hold {:.1}% of the rel MSE",
            100.0 * e.worst_percent_share
        );
    }
    Ok(())
}

pub(crate) fn merge(args: MergeArgs) -> Result<()> {
    check_output(&args.out)?;
    if !args
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
    {
        bail!(
            "{}: --out must end in .exr (a PNG preview is written beside it)",
            args.out.display()
        );
    }
    let png = preview_path(&args.out);
    let state_file = state_path(&args.out);
    let outputs = [
        ("image", args.out.as_path()),
        ("preview", png.as_path()),
        ("state", state_file.as_path()),
    ];
    let inputs: Vec<(&str, &Path)> = args
        .states
        .iter()
        .map(|p| ("merged state", p.as_path()))
        .collect();
    simppm::io::output::check_outputs(&outputs, &inputs)?;
    let _locks = outputs
        .iter()
        .map(|&(what, path)| OutputLock::acquire(what, path))
        .collect::<simppm::Result<Vec<_>>>()?;
    let states = args
        .states
        .iter()
        .map(|p| RenderState::read(p).map(|s| (p.clone(), s)))
        .collect::<simppm::Result<Vec<_>>>()?;
    let merged = simppm::film::state::merge(&states)?;
    merged.film.write(&args.out, Some(&png))?;
    merged.write(&state_file)?;
    eprintln!(
        "merged {} states: passes 1..{} into {}, {} and {}",
        states.len(),
        merged.film.next_pass() - 1,
        args.out.display(),
        png.display(),
        state_file.display()
    );
    Ok(())
}
