//! Where a dataset or result came from: omrl version and git revision.

/// The omrl version (the workspace crate version).
pub const OMRL_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git revision the binary was built from (`-dirty` when tracked files had changes, `unknown`
/// outside a git checkout). Recorded in every manifest and result file.
pub const GIT_REVISION: &str = env!("OMRL_GIT_REVISION");
