//! Formation slots, the communication tree and slot reassignment (paper sec. 3.1, MODEL §6).
