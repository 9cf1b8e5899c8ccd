//! Surface sampling: area-weighted random points and farthest-point sampling.
