//! The commands of the `simppm` binary, one module each with its options
//! (`main.rs` holds the command line and dispatches), and the pieces they
//! share.

#[cfg(feature = "bench")]
pub(crate) mod bench;
/// Without the `bench` feature the benchmark commands say how to get them.
#[cfg(not(feature = "bench"))]
pub(crate) mod bench {
    use super::bench_args::{BenchQualityArgs, BenchSearchArgs, BenchSearchOneArgs};
    use anyhow::Result;

    fn unavailable(command: &str) -> Result<()> {
        anyhow::bail!(
            "{command} is a benchmark command, built only with the `bench` feature: \
             cargo build --release --features bench (or cargo run --release --features bench -- {command} ...)"
        )
    }
    pub(crate) fn bench_quality(_: BenchQualityArgs) -> Result<()> {
        unavailable("bench-quality")
    }
    pub(crate) fn bench_search(_: BenchSearchArgs) -> Result<()> {
        unavailable("bench-search")
    }
    pub(crate) fn bench_search_one(_: BenchSearchOneArgs) -> Result<()> {
        unavailable("bench-search-one")
    }
}
pub(crate) mod bench_args;
pub(crate) mod bench_kernels;
pub(crate) mod compare;
pub(crate) mod devices;
pub(crate) mod dump;
mod interrupt;
pub(crate) mod merge;
mod outputs;
mod progress;
pub(crate) mod render;
mod scene_args;
