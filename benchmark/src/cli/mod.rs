//! The `omrl` subcommands: argument types (clap) and their drivers. The binary's `main.rs` only
//! dispatches here, so the commands are testable as library calls.

pub mod analysis;
pub mod bench;
pub mod collect;
pub mod dataset;
pub mod env;
pub mod report;
pub mod train;

use crate::profile::Profile;

/// `omrl profile NAME`: prints the profile as TOML.
pub fn show_profile(name: &str) -> anyhow::Result<()> {
    let p = Profile::load(name)?;
    print!("{}", toml::to_string_pretty(&p)?);
    Ok(())
}

/// `omrl methods`: a Markdown table of every registered method.
pub fn list_methods() -> anyhow::Result<()> {
    println!("| method | default test protocol | what it is | spec |");
    println!("|---|---|---|---|");
    for m in omrl_agents::methods::REGISTRY {
        println!("| {} | {} | {} | {} |", m.name, m.default_protocol, m.description, m.section);
    }
    Ok(())
}

/// `omrl envs`: a Markdown table of every task family.
pub fn list_envs() -> anyhow::Result<()> {
    println!("| family | obs | act | dt | horizon | train/test | what varies |");
    println!("|---|---|---|---|---|---|---|");
    for f in omrl_sim::families() {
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
    Ok(())
}
