//! `simppm merge`: render states of pass ranges summed into one image.

use super::outputs::check_exr_output;
use anyhow::Result;
use clap::Args;
use simppm::film::preview_path;
use simppm::film::state::{state_path, RenderState};
use simppm::io::output::OutputLock;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub(crate) struct MergeArgs {
    /// States of renders of disjoint, contiguous pass ranges (from --passes-from/--passes-to).
    #[arg(required = true)]
    states: Vec<PathBuf>,
    /// Output EXR of the merged image (a PNG preview and a merged state are written beside it).
    #[arg(short, long)]
    out: PathBuf,
}

pub(crate) fn merge(args: MergeArgs) -> Result<()> {
    check_exr_output(&args.out)?;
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
