// Embedding Python: link libpython with an rpath to the interpreter's own lib dir, so the
// loader does not pick up another libpython (notes/DEPENDENCIES.md §3).
fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
}
