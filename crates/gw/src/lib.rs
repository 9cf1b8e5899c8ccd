//! noniso-gw (under construction).
