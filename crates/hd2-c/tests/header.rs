//! The committed C header `include/hd2.h` is what cbindgen generates from the crate's source
//! today: a changed signature without a regenerated header fails here (`HD2_BLESS=1` rewrites
//! it).

use std::path::Path;

#[test]
fn header_is_current() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).unwrap();
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen parses the crate")
        .write(&mut generated);
    let generated = String::from_utf8(generated).unwrap();
    let path = dir.join("include/hd2.h");
    if std::env::var_os("HD2_BLESS").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "include/hd2.h is stale: run HD2_BLESS=1 cargo test -p hd2-c --test header"
    );
    for name in [
        "hd2_servo_step",
        "hd2_servo_new",
        "hd2_device_preset",
        "hd2_last_error",
        "hd2_servo_conditioning",
        "HD2_ERROR_PANIC",
    ] {
        assert!(generated.contains(name), "{name} missing from the header");
    }
}
