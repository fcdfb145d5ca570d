//! The `omrl` program, built by the test crate so that tests/tests/cli.rs and hostile_inputs.rs
//! can run it as a user would (Cargo gives integration tests the paths of their own crate's
//! binaries only).

fn main() -> std::process::ExitCode {
    omrl_bench::cli::entry::main()
}
