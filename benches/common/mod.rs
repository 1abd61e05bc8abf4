//! What the benchmarks without criterion share: their command-line options.

/// The value of option `name` (`--frames 300`) on the bench's command line, or `default`.
pub fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map_or(default, |v| v.parse().unwrap_or_else(|_| panic!("{name} {v}: not a number")))
}
