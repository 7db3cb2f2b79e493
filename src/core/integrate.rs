//! Fixed-step RK4 integration with zero-order-hold input (MODEL §7).
