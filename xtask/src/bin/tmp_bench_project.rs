#![allow(dead_code)]
#[path = "../bench_project.rs"]
mod bench_project;
#[path = "../pyenv.rs"]
mod pyenv;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Err(e) = bench_project::run(&args) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
