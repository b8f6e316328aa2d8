//! The STL shield (DESIGN §4). Built out in the shield issue; this crate only wires the
//! dependency on [`stl`] for now.

pub use stl;
