//! Mesh file I/O.
