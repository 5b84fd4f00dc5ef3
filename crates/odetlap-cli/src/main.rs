//! `odetlap`: compress and decompress terrain elevation grids with ODETLAP.
//!
//! A thin layer: parse flags, read and write files, print. The work is in the `odetlap`
//! and `odetlap-raster` crates.
#![forbid(unsafe_code)]

#[cfg(feature = "research")]
mod bench;
mod compress;
mod config_opt;
mod decompress;
mod demo;
mod eval;
#[cfg(feature = "research")]
mod experiment;
mod files;
mod grid;
mod info;
#[cfg(feature = "research")]
mod rd;
mod render;

use clap::{Parser, Subcommand};

/// Lossy terrain (DEM) compression with the Over-determined Laplacian approximation.
#[derive(Parser)]
#[command(name = "odetlap", version, about, long_about = None)]
struct Cli {
    /// Worker threads for tiled grids [default: all cores]. Results do not depend on it.
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Compress a GeoTIFF, SRTM .hgt, ESRI ASCII grid, EHdr/ENVI raw band, DTED or USGS DEM into an .odtl file.
    Compress(compress::CompressOpt),
    /// Rebuild a raster from an .odtl file (format from the output's extension).
    Decompress(decompress::DecompressOpt),
    /// Error of a reconstruction against its original, over the original's valid cells.
    Eval(eval::EvalOpt),
    /// Header, parameters and stream sizes of an .odtl file.
    Info(info::InfoOpt),
    /// Compress and decompress a built-in synthetic terrain and print the error table.
    Demo(demo::DemoOpt),
    /// Build a raster from scattered XYZ points and contour lines (or the paper's Figure 2).
    Grid(grid::GridOpt),
    /// Research: time compression and decompression (build with --release), RD sweeps.
    #[cfg(feature = "research")]
    Bench(Box<bench::BenchOpt>),
    /// Research: the paper's experiments (Tables 1-3, Figures 7 and 9) on any DEMs.
    #[cfg(feature = "research")]
    Experiment(experiment::ExperimentOpt),
}

/// Help and version go out as clap prints them (exit 0); a command line that does not
/// parse is one line on stderr, `odetlap: error: ...` (exit 2), without clap's usage
/// block and tips.
fn exit_on_parse_error(e: clap::Error) -> ! {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit();
    }
    let text = e.render().to_string();
    let first = text
        .lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("the command line does not parse")
        .trim()
        .trim_start_matches("error: ");
    // A value that is too long to show (a huge list) is cut.
    let first: String = if first.chars().count() > 300 {
        first.chars().take(300).chain("...".chars()).collect()
    } else {
        first.to_string()
    };
    eprintln!("odetlap: error: {first} (see odetlap --help)");
    std::process::exit(2);
}

fn main() {
    odetlap_malloc::keep_freed_memory();
    let cli = Cli::try_parse().unwrap_or_else(|e| exit_on_parse_error(e));
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = cli.threads {
        if n == 0 {
            eprintln!("odetlap: error: --threads must be at least 1");
            std::process::exit(2);
        }
        pool = pool.num_threads(n);
    }
    let result = match pool.build() {
        Ok(pool) => pool.install(|| run(cli.command)),
        Err(e) => Err(anyhow::anyhow!(
            "starting {} threads: {e}",
            cli.threads.unwrap_or(0)
        )),
    };
    finish(result)
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Compress(o) => compress::run(o),
        Command::Decompress(o) => decompress::run(o),
        Command::Eval(o) => eval::run(o),
        Command::Info(o) => info::run(o),
        Command::Demo(o) => demo::run(o),
        #[cfg(feature = "research")]
        Command::Bench(o) => bench::run(*o),
        Command::Grid(o) => grid::run(o),
        #[cfg(feature = "research")]
        Command::Experiment(o) => experiment::run_experiment(o),
    }
}

fn finish(result: anyhow::Result<()>) {
    if let Err(err) = result {
        // A closed pipe (`odetlap info x | head`) is not a failure.
        if err
            .chain()
            .filter_map(|e| e.downcast_ref::<std::io::Error>())
            .any(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
        {
            std::process::exit(0);
        }
        eprintln!("odetlap: error: {err:#}");
        std::process::exit(2);
    }
}
