//! Temporary driver for xtask/src/bench_eigen.rs until it is wired into `cargo xtask`.
#[path = "../../../xtask/src/bench_eigen.rs"]
mod bench_eigen;
mod pyenv {
    use std::path::PathBuf;
    pub fn workspace_root() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
    }
    pub use noniso_shim::*;
    mod noniso_shim {
        pub fn median(xs: &[f64]) -> f64 {
            let mut v = xs.to_vec();
            v.sort_by(f64::total_cmp);
            let n = v.len();
            if n % 2 == 1 {
                v[n / 2]
            } else {
                0.5 * (v[n / 2 - 1] + v[n / 2])
            }
        }
        pub fn run_script(script: &str, args: &[String]) -> Result<String, String> {
            let root = super::workspace_root();
            let out = std::process::Command::new(root.join("target/xtask-venv/bin/python"))
                .arg(root.join("xtask/py").join(script))
                .args(args)
                .output()
                .map_err(|e| e.to_string())?;
            if !out.status.success() {
                return Err(String::from_utf8_lossy(&out.stderr).into_owned());
            }
            Ok(String::from_utf8_lossy(&out.stdout).into_owned())
        }
    }
}
mod data {
    pub fn data_root() -> std::path::PathBuf {
        super::pyenv::workspace_root().join("../shared/data")
    }
}
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Err(e) = bench_eigen::run(&args) {
        eprintln!("{e}");
        std::process::exit(1);
    }
}
