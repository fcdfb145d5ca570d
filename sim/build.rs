//! With the `mujoco` feature, links the embedded Python with an rpath to its own libpython
//! (docs/physics.md §3.2: otherwise the loader may pick the system's libpython of another patch
//! release). Without it, nothing.

fn main() {
    #[cfg(feature = "mujoco")]
    pyo3_build_config::add_libpython_rpath_link_args();
}
