//! noniso-eval (under construction).
