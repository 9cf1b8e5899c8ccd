//! Generated test meshes with analytic ground truth.
