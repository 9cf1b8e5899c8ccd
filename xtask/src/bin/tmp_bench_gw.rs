#[path = "../pyenv.rs"]
#[allow(dead_code)]
mod pyenv;
#[path = "../bench_gw.rs"]
mod bench_gw;
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if let Err(e) = bench_gw::run(&a) {
        eprintln!("{e}");
        std::process::exit(1);
    }
}
