//! Links the MuJoCo shared library from the PyPI wheel (unpacked by `just setup`) and bakes
//! an rpath, so the binary finds `libmujoco.so` without `LD_LIBRARY_PATH`.
use std::path::PathBuf;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=WSRL_ASSETS");
    println!("cargo::rerun-if-changed=build.rs");
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let lib_dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| manifest.join(".deps/mujoco/lib"));
    if !lib_dir.join("libmujoco.so").exists() {
        println!(
            "cargo::warning=MuJoCo not found at {}: run `just setup` first",
            lib_dir.display()
        );
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
    let assets = std::env::var("WSRL_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| manifest.join(".deps/assets"));
    println!("cargo::rustc-env=WSRL_DEFAULT_ASSETS={}", assets.display());
    println!("cargo::rustc-env=WSRL_MUJOCO_LIB_DIR={}", lib_dir.display());
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(&manifest)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo::rustc-env=WSRL_BUILD_COMMIT={commit}");
    let rustc = std::process::Command::new(std::env::var("RUSTC").unwrap_or("rustc".into()))
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo::rustc-env=WSRL_RUSTC_VERSION={rustc}");
}
