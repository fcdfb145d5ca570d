//! Method-owned config sections (docs/extending.md §A new method). The backbone's config knows
//! only the backbone; a method's hyperparameters are a typed section the method declares beside
//! its code ([`MethodConfig`]), with its defaults and its validation. [`MetaConfig`] carries the
//! sections as TOML tables under their names (`csro`, `corro`, …): a family's reference and a
//! profile may set any of their keys, and a run keeps only the sections its method reads.

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::config::{MetaConfig, Sections, merge_toml};
use crate::validate::InvalidValue;

/// A method's hyperparameters: a section of [`MetaConfig`] named [`Self::SECTION`], read with
/// [`MetaConfig::section`]. Unknown keys must be refused (`#[serde(deny_unknown_fields)]`).
pub trait MethodConfig: Serialize + DeserializeOwned + Default {
    /// The section's name in profiles (`[train.point.NAME]`), family references and `run.json`.
    const SECTION: &'static str;

    /// Checks every value against its rule (docs/robustness.md §Configs), naming the dotted key
    /// (`NAME.key`).
    fn validate(&self) -> Result<(), InvalidValue>;
}

/// A config section as the registry sees it, without its type: its name, its defaults and its
/// check ([`SectionSpec::of`] makes one for a [`MethodConfig`]).
#[derive(Clone, Copy)]
pub struct SectionSpec {
    /// The section's name.
    pub name: &'static str,
    defaults: fn() -> toml::Table,
    complete: fn(toml::Table) -> Result<toml::Table, InvalidValue>,
}

impl std::fmt::Debug for SectionSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SectionSpec").field("name", &self.name).finish_non_exhaustive()
    }
}

fn defaults_of<T: MethodConfig>() -> toml::Table {
    toml::Table::try_from(T::default()).expect("a section's defaults serialise")
}

fn complete_as<T: MethodConfig>(table: toml::Table) -> Result<toml::Table, InvalidValue> {
    let parsed: T = table.try_into().map_err(|e: toml::de::Error| InvalidValue {
        key: T::SECTION.to_owned(),
        value: "this section".to_owned(),
        rule: e.message().trim().to_owned(),
    })?;
    parsed.validate()?;
    Ok(toml::Table::try_from(parsed).expect("a parsed section serialises"))
}

impl SectionSpec {
    /// The section of `T`.
    pub const fn of<T: MethodConfig>() -> Self {
        Self { name: T::SECTION, defaults: defaults_of::<T>, complete: complete_as::<T> }
    }

    /// The section's defaults with `partial`'s keys applied, parsed (unknown keys and wrong types
    /// refused, naming the section) and validated; returned in full.
    pub fn complete(&self, partial: Option<&toml::Table>) -> Result<toml::Table, InvalidValue> {
        let mut table = (self.defaults)();
        if let Some(p) = partial {
            merge_toml(&mut table, p);
        }
        (self.complete)(table)
    }
}

/// The table of section `name` in `sections`, if it has one.
fn table<'a>(sections: &'a Sections, name: &str) -> Option<&'a toml::Table> {
    sections.get(name).and_then(toml::Value::as_table)
}

impl MetaConfig {
    /// The method section `T`: its defaults with the keys this config sets.
    ///
    /// # Panics
    /// If the section's keys do not parse as `T`. Every config a command uses was checked by
    /// [`MetaConfig::keep_sections`] or the profile's validation first, so this is a bug.
    pub fn section<T: MethodConfig>(&self) -> T {
        let table = SectionSpec::of::<T>()
            .complete(table(&self.sections, T::SECTION))
            .unwrap_or_else(|e| panic!("section `{}` was not validated: {e}", T::SECTION));
        table.try_into().expect("a completed section parses")
    }

    /// Changes the method section `T` (its defaults first if this config does not have it yet).
    pub fn edit<T: MethodConfig>(&mut self, change: impl FnOnce(&mut T)) {
        let mut value = self.section::<T>();
        change(&mut value);
        let value = toml::Table::try_from(value).expect("a section serialises");
        self.sections.insert(T::SECTION.to_owned(), toml::Value::Table(value));
    }

    /// The config with exactly the sections in `reads`, each completed and validated: what
    /// defines a run of a method that reads those (the others cannot change it). Errors name the
    /// dotted key.
    pub fn keep_sections(&self, reads: &[SectionSpec]) -> Result<Self, InvalidValue> {
        let mut c = self.clone();
        c.sections = reads
            .iter()
            .map(|s| Ok((s.name.to_owned(), toml::Value::Table(s.complete(table(&self.sections, s.name))?))))
            .collect::<Result<_, InvalidValue>>()?;
        Ok(c)
    }

    /// Checks every section against `known` (all the sections registered methods read): an
    /// unknown name is refused, naming the known ones, and each known one is completed and
    /// validated.
    pub fn validate_sections(&self, known: &[SectionSpec]) -> Result<(), InvalidValue> {
        for (name, value) in &self.sections {
            let Some(spec) = known.iter().find(|s| s.name == name) else {
                let names: Vec<&str> = known.iter().map(|s| s.name).collect();
                return Err(InvalidValue {
                    key: name.clone(),
                    value: "a section".to_owned(),
                    rule: format!("no method reads it (sections: {})", names.join(", ")),
                });
            };
            spec.complete(value.as_table())?;
        }
        Ok(())
    }
}
