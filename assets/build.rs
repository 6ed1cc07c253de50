// The one setting dexforge reads is mujoco-rs's own MUJOCO_DYNAMIC_LINK_DIR, which points at
// <cache>/mujoco-<version>/lib (the workspace sets it in .cargo/config.toml). Third-party assets
// live in the same cache, so their location is derived from it at build time.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let cache = std::env::var("MUJOCO_DYNAMIC_LINK_DIR")
        .ok()
        .map(std::path::PathBuf::from)
        .and_then(|lib| lib.parent()?.parent().map(|p| p.to_path_buf()))
        .map(|p| p.display().to_string())
        .unwrap_or_default();
    println!("cargo::rustc-env=DEXFORGE_CACHE_DIR={cache}");
}
