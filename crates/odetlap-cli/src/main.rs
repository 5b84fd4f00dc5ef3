//! `odetlap`: compress and decompress terrain elevation grids with ODETLAP.
//!
//! A thin layer: parse flags, read and write files, print. The work is in the `odetlap`
//! and `odetlap-raster` crates.

mod bench;
mod compress;
mod config_opt;
mod decompress;
mod demo;
mod eval;
mod experiment;
mod files;
mod grid;
mod info;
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
    /// Compress a GeoTIFF, SRTM .hgt or ESRI ASCII grid into an .odtl file.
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
    Bench(Box<bench::BenchOpt>),
    /// Research: the paper's experiments (Tables 1-3, Figures 7 and 9) on any DEMs.
    Experiment(experiment::ExperimentOpt),
}

fn main() {
    let cli = Cli::parse();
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
        Command::Bench(o) => bench::run(*o),
        Command::Grid(o) => grid::run(o),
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
