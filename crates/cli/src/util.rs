//! Shared helpers of the subcommands: errors, JSON output, timing, progress bars.

/// Boxed error for subcommands (messages already name what and where).
pub type CliError = Box<dyn std::error::Error + Send + Sync>;

/// Prints a JSON value, pretty, on stdout.
pub fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).unwrap_or_else(|_| "{}".into())
    );
}

/// A progress bar on stderr, hidden when stderr is not a terminal.
#[allow(dead_code)]
pub fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(len);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix:>12} [{bar:40}] {pos}/{len} {elapsed_precise} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// Refuses an output path that names one of the command's inputs, or another output (the
/// same file reached through a symbolic link or another spelling counts): writing it would
/// destroy the input without a word.
pub fn check_outputs(
    inputs: &[(&str, Option<&std::path::Path>)],
    outputs: &[(&str, Option<&std::path::Path>)],
) -> Result<(), CliError> {
    let same = |a: &std::path::Path, b: &std::path::Path| match (
        std::fs::canonicalize(a),
        std::fs::canonicalize(b),
    ) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    };
    for (i, (oflag, o)) in outputs.iter().enumerate() {
        let Some(o) = o else { continue };
        if o.as_os_str() == "-" {
            continue;
        }
        for (iflag, p) in inputs {
            if let Some(p) = p
                && same(o, p)
            {
                return Err(format!(
                    "{oflag} {} is also the input {iflag}: refusing to overwrite an input (name another output file)",
                    o.display()
                )
                .into());
            }
        }
        for (oflag2, o2) in &outputs[i + 1..] {
            if let Some(o2) = o2
                && same(o, o2)
            {
                return Err(
                    format!("{oflag} and {oflag2} name the same file {}", o.display()).into(),
                );
            }
        }
    }
    Ok(())
}
