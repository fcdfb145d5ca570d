//! The `omrl` subcommands: argument types (clap) and their drivers. The binary's `main.rs` only
//! dispatches here, so the commands are testable as library calls.

pub mod analysis;
pub mod bench;
mod bench_trace;
pub mod collect;
pub mod dataset;
pub mod entry;
pub mod env;
pub mod report;
pub mod sweep;
pub mod train;

use omrl_agents::validate::{MAX_STEPS, Rules};

use crate::profile::Profile;

/// The most training runs or collection tasks at once (`--jobs`).
pub const MAX_JOBS: usize = 1024;
/// The most seeds per method (`--seeds`).
pub const MAX_SEEDS: usize = 10_000;

/// A count flag, checked by the rules config values are checked by (docs/robustness.md §Configs).
fn count_flag(text: &str, flag: &str, min: usize, max: usize) -> Result<usize, String> {
    let v: usize = text.parse().map_err(|_| format!("`{text}` is not a whole number ≥ 0"))?;
    let r = Rules::new("");
    if min == 0 { r.count_or_zero(flag, v, max) } else { r.count(flag, v, max) }
        .map_err(|e| e.to_string())?;
    Ok(v)
}

/// `--jobs`: 1 to [`MAX_JOBS`].
pub(crate) fn jobs_flag(text: &str) -> Result<usize, String> {
    count_flag(text, "--jobs", 1, MAX_JOBS)
}

/// `--seeds`: 1 to [`MAX_SEEDS`].
pub(crate) fn seeds_flag(text: &str) -> Result<u64, String> {
    count_flag(text, "--seeds", 1, MAX_SEEDS).map(|v| v as u64)
}

/// `--steps`, `--iters`, `--budget`: 1 to [`MAX_STEPS`].
pub(crate) fn steps_flag(text: &str) -> Result<usize, String> {
    count_flag(text, "a step count", 1, MAX_STEPS)
}

/// `--max-iterations`, `--random-steps`: 0 to [`MAX_STEPS`].
pub(crate) fn steps_or_zero_flag(text: &str) -> Result<usize, String> {
    count_flag(text, "a step count", 0, MAX_STEPS)
}

/// `omrl profile NAME`: prints the profile as TOML.
pub fn show_profile(name: &str) -> anyhow::Result<()> {
    let p = Profile::load(name)?;
    print!("{}", toml::to_string_pretty(&p)?);
    Ok(())
}

/// `omrl methods`: a Markdown table of every registered method, with the config sections it
/// reads and the losses it logs (docs/extending.md §A new method).
pub fn list_methods() -> anyhow::Result<()> {
    println!("| method | default test protocol | what it is | config sections | logged losses | spec |");
    println!("|---|---|---|---|---|---|");
    let or_dash = |v: Vec<&str>| if v.is_empty() { "—".to_owned() } else { v.join(", ") };
    for m in omrl_agents::methods::REGISTRY {
        println!(
            "| {} | {} | {} | {} | {} | {} |",
            m.name,
            m.default_protocol,
            m.description,
            or_dash(m.sections.iter().map(|s| s.name).collect()),
            or_dash(m.logs.iter().map(|l| l.column).collect()),
            m.section
        );
    }
    Ok(())
}

/// `omrl envs`: a Markdown table of every task family, then each family's caveats.
pub fn list_envs() -> anyhow::Result<()> {
    println!("| family | obs | act | dt | horizon | train/test | what varies |");
    println!("|---|---|---|---|---|---|---|");
    let families = omrl_sim::families();
    for f in &families {
        let s = f.split();
        println!(
            "| {} | {} | {} | {} | {} | {}/{} | {} |",
            f.name(),
            f.obs_dim(),
            f.action_dim(),
            f.dt().map_or("—".to_owned(), |dt| format!("{dt}")),
            f.horizon(),
            s.train.len(),
            s.test.len(),
            f.description()
        );
    }
    let caveats: Vec<String> = families
        .iter()
        .flat_map(|f| f.caveats().iter().map(move |c| format!("- `{}`: {c}", f.name())))
        .collect();
    if !caveats.is_empty() {
        println!("\nAgainst the reference's runs:\n{}", caveats.join("\n"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn count_flags_are_bounded_and_name_the_flag() {
        assert_eq!(jobs_flag("2"), Ok(2));
        let e = jobs_flag("1000000").unwrap_err();
        assert!(e.contains("--jobs") && e.contains("1024"), "{e}");
        assert!(seeds_flag("0").unwrap_err().contains("--seeds"));
        assert!(steps_flag("-3").unwrap_err().contains("not a whole number"));
        assert_eq!(steps_or_zero_flag("0"), Ok(0));
    }
}
