//! The commands of the `simppm` binary, one module each (`main.rs` holds
//! the command line and dispatches).

#[cfg(feature = "bench")]
pub(crate) mod bench;
/// Without the `bench` feature the benchmark commands say how to get them.
#[cfg(not(feature = "bench"))]
pub(crate) mod bench {
    use crate::{BenchQualityArgs, BenchSearchArgs, BenchSearchOneArgs, Result};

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
mod dump;
mod images;
mod render;
mod vulkan;

pub(crate) use dump::*;
pub(crate) use images::*;
pub(crate) use render::*;
pub(crate) use vulkan::*;
