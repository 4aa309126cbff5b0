//! The `simppm` command line: the subcommands and their dispatch (each
//! subcommand's options live beside it, in `cmd/`).

use clap::{Parser, Subcommand};

/// `println!` for the commands' results: a closed pipe (`simppm compare …
/// | head`) ends the process quietly, as command-line tools do, instead of
/// panicking; any other failure to write is an error.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout().lock(), $($t)*) {
            $crate::stdout_failed(e);
        }
    }};
}

mod cmd;

/// Ends the process after a failed write to standard output: quietly
/// where the reader has gone (a closed pipe), with an error otherwise.
fn stdout_failed(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    eprintln!("error: writing to standard output: {e}");
    std::process::exit(1);
}

#[derive(Parser, Debug)]
#[command(
    name = "simppm",
    version,
    about = "Progressive photon mapping with a simultaneous hierarchical range search"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene (the embedded Cornell box when no SCENE is given).
    Render(cmd::render::RenderArgs),
    /// Write one pass's query locations and photons to a file (format in docs/ARCHITECTURE.md).
    DumpPass(cmd::dump::DumpArgs),
    /// Sum render states of pass ranges into the image of their union.
    Merge(cmd::merge::MergeArgs),
    /// Compare an image with a reference: relative MSE, RMSE, luminance ratio, an error map.
    Compare(cmd::compare::CompareArgs),
    /// List the Vulkan devices (name, type, driver, subgroup size, memory).
    Devices,
    /// Measure the Vulkan kernels (scan, segmented scan, boxes, compaction) against a buffer copy.
    BenchKernels(cmd::bench_kernels::BenchKernelsArgs),
    /// Time the range-search methods on the same passes (dumped or generated from scenes).
    BenchSearch(cmd::bench_args::BenchSearchArgs),
    /// Image error against a long path-traced reference at equal render time, per configuration.
    BenchQuality(cmd::bench_args::BenchQualityArgs),
    /// One measurement of bench-search, in a process of its own (prints one JSON object).
    #[command(hide = true)]
    BenchSearchOne(cmd::bench_args::BenchSearchOneArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => cmd::render::render(args),
        Command::DumpPass(args) => cmd::dump::dump_pass(args),
        Command::Merge(args) => cmd::merge::merge(args),
        Command::Compare(args) => cmd::compare::compare(args),
        Command::Devices => cmd::devices::list_devices(),
        Command::BenchKernels(args) => cmd::bench_kernels::bench_kernels(args),
        Command::BenchSearch(args) => cmd::bench::bench_search(args),
        Command::BenchQuality(args) => cmd::bench::bench_quality(args),
        Command::BenchSearchOne(args) => cmd::bench::bench_search_one(args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
