//! noniso-project (under construction).
