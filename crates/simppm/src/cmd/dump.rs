//! `simppm dump-pass`: one pass's query locations and photons, written for the benchmarks.

use crate::*;

pub(crate) fn dump_pass(args: DumpArgs) -> Result<()> {
    check_output(&args.out)?;
    if args.pass == 0 {
        bail!("--pass is 1-based: it must be at least 1");
    }
    let scene = load_scene(&args.scene)?;
    simppm::io::output::check_outputs(&[("dump", args.out.as_path())], &scene_inputs(&scene))?;
    let _lock = OutputLock::acquire("dump", &args.out)?;
    let renderer = Renderer::new(&scene, settings(&args.scene, Integrator::Ppm))?;
    let dump = renderer.pass_inputs(args.pass);
    dump.write(&args.out)?;
    eprintln!(
        "wrote {}: pass {}, radius {}, {} queries, {} photons",
        args.out.display(),
        dump.pass,
        dump.radius,
        dump.queries.len(),
        dump.photons.len()
    );
    Ok(())
}
