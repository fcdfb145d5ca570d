//! The registry of task families by name.

use crate::TaskFamily;
use crate::locomotion::{Backend, contact_force_families, locomotion_families};
use crate::point_robot::{PointRobot, SparseMode};

/// A family name the registry does not know; the message lists the known names.
#[derive(Debug, Clone, thiserror::Error)]
#[error("unknown task family `{name}` (known: {known})")]
pub struct UnknownFamily {
    /// The name asked for.
    pub name: String,
    /// The known names, comma-separated.
    pub known: String,
}

/// Every family this crate provides, in listing order (the locomotion ones on rapier's reference
/// profile).
pub fn families() -> Vec<Box<dyn TaskFamily>> {
    let mut all: Vec<Box<dyn TaskFamily>> = vec![
        Box::new(PointRobot::dense()),
        Box::new(PointRobot::sparse(SparseMode::Linear)),
        Box::new(PointRobot::sparse(SparseMode::Binary)),
        Box::new(PointRobot::idaq_setting_a()),
        Box::new(PointRobot::idaq_setting_b()),
        Box::new(PointRobot::idaq_setting_c()),
    ];
    all.extend(locomotion_families(Backend::default()));
    all.extend(contact_force_families(Backend::default()));
    all
}

/// The family registered as `name`.
pub fn family_by_name(name: &str) -> Result<Box<dyn TaskFamily>, UnknownFamily> {
    let all = families();
    let known = all.iter().map(|f| f.name().to_owned()).collect::<Vec<_>>().join(", ");
    all.into_iter().find(|f| f.name() == name).ok_or(UnknownFamily { name: name.into(), known })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_resolvable() {
        let names: Vec<String> = families().iter().map(|f| f.name().to_owned()).collect();
        let mut dedup = names.clone();
        dedup.sort();
        dedup.dedup();
        assert_eq!(dedup.len(), names.len());
        for n in &names {
            assert_eq!(family_by_name(n).unwrap().name(), n);
        }
        let e = family_by_name("point-robbot").err().unwrap().to_string();
        assert!(e.contains("point-robbot") && e.contains("point-robot"));
    }
}
