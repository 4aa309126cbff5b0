//! `simppm dump-pass`: one pass's query locations and photons, written for the benchmarks.

use super::outputs::{check_output, scene_inputs};
use super::scene_args::{load_scene, settings, SceneArgs};
use anyhow::{bail, Result};
use clap::Args;
use simppm::film::MAX_PASS;
use simppm::io::output::OutputLock;
use simppm::{Integrator, Renderer};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub(crate) struct DumpArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Pass index to dump (1-based, at most 4294967294).
    #[arg(long, default_value_t = 1)]
    pass: u32,
    /// Output file.
    #[arg(short, long)]
    out: PathBuf,
}

pub(crate) fn dump_pass(args: DumpArgs) -> Result<()> {
    check_output(&args.out)?;
    if args.pass == 0 {
        bail!("--pass is 1-based: it must be at least 1");
    }
    if args.pass > MAX_PASS {
        bail!("--pass {} is beyond the last pass number {MAX_PASS}", args.pass);
    }
    let scene = load_scene(&args.scene)?;
    simppm::io::output::check_outputs(&[("dump", args.out.as_path())], &scene_inputs(&scene))?;
    let _lock = OutputLock::acquire("dump", &args.out)?;
    let renderer = Renderer::new(&scene, settings(&args.scene, Integrator::Ppm, &scene)?)?;
    let dump = renderer.pass_inputs(args.pass);
    simppm::io::output::write_atomically(&args.out, &dump.to_bytes())?;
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
