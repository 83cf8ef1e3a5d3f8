//! Gives the shared library the SONAME it is installed under (`libhd2_c.so`), so programs
//! linked against it record that name, not a build path.

fn main() {
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libhd2_c.so");
    }
}
