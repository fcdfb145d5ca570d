//! `omrl`: offline meta-RL benchmarks from env to dataset to trained agents
//! ([`omrl_bench::cli::entry`] is the program).

fn main() -> std::process::ExitCode {
    omrl_bench::cli::entry::main()
}
