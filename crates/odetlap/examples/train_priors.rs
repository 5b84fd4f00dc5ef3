//! Writes the starting states of the detail layer's primed run coder, learned from
//! terrains made in code (`odetlap::bench::detail_priors`), to the file it is given:
//!
//! ```text
//! cargo run --release -p odetlap --features bench --example train_priors -- \
//!     crates/odetlap/src/codec/detail_priors.bin
//! ```

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(out) = std::env::args().nth(1) else {
        return Err("usage: train_priors OUT_FILE".into());
    };
    let table = odetlap::bench::detail_priors()?;
    std::fs::write(&out, &table)?;
    let learned = table.chunks_exact(3).filter(|e| e[2] > 0).count();
    println!(
        "{out}: {} models, {learned} with a learned starting state",
        table.len() / 3
    );
    Ok(())
}
