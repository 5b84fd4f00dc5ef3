//! The committed `include/odetlap.h` is what cbindgen makes of this crate now. After a
//! change to the API, write it again with `ODETLAP_BLESS=1 cargo test -p odetlap-c --test header`.

use std::path::Path;

#[test]
fn the_committed_header_is_current() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).unwrap();
    let mut made = Vec::new();
    cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen reads the crate")
        .write(&mut made);
    let path = crate_dir.join("include/odetlap.h");
    if std::env::var_os("ODETLAP_BLESS").is_some() {
        std::fs::write(&path, &made).unwrap();
    }
    let committed = std::fs::read(&path).unwrap_or_default();
    assert!(
        committed == made,
        "include/odetlap.h is not what cbindgen makes of the crate: run \
         ODETLAP_BLESS=1 cargo test -p odetlap-c --test header and commit it"
    );
}
