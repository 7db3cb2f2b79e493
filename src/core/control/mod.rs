//! Observers, controllers and their auxiliary systems (paper sec. 3.3-3.4, MODEL §4-§5, §8).
