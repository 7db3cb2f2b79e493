//! The fixed-time extended state observer (paper eq. 12-13, MODEL §3).
