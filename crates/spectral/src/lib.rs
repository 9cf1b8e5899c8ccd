//! noniso-spectral (under construction).
