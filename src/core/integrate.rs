//! Fixed-step classical RK4 with zero-order-hold input (MODEL §7), generic over any `Copy` state
//! with `+` and `* f64` (a [`PlantState`](crate::core::vehicle::PlantState), an nalgebra
//! `SVector`, or a caller's combined plant-plus-observer state). Stage times are `t`, `t + h/2`
//! and `t + h`; the caller supplies `t = step_index · h` from an integer clock. Nothing is
//! allocated: states live on the stack.

use std::ops::{Add, Mul};

use crate::core::error::SimError;

/// One classical RK4 step of length `h` from time `t`:
/// `y ← y + h/6 (k1 + 2 k2 + 2 k3 + k4)`. If any stage fails, `y` is left unchanged.
#[inline]
pub fn rk4_step<S, F>(mut f: F, t: f64, h: f64, y: &mut S) -> Result<(), SimError>
where
    S: Copy + Add<Output = S> + Mul<f64, Output = S>,
    F: FnMut(f64, &S) -> Result<S, SimError>,
{
    let half = 0.5 * h;
    let y0 = *y;
    let k1 = f(t, &y0)?;
    let k2 = f(t + half, &(y0 + k1 * half))?;
    let k3 = f(t + half, &(y0 + k2 * half))?;
    let k4 = f(t + h, &(y0 + k3 * h))?;
    *y = y0 + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// For y' = -y one step is the degree-4 Taylor polynomial of e^-h (Butcher 2016, sec. 23).
    #[test]
    fn one_step_of_decay_is_the_fourth_order_taylor_polynomial() {
        let h = 0.1;
        let mut y = Vector2::new(1.0, 2.0);
        rk4_step(|_, y: &Vector2<f64>| Ok(-*y), 0.0, h, &mut y).unwrap();
        let p = 1.0 - h + h * h / 2.0 - h * h * h / 6.0 + h * h * h * h / 24.0;
        assert!(
            (y[0] - p).abs() < 1e-15 && (y[1] - 2.0 * p).abs() < 1e-15,
            "{y}"
        );
    }

    #[test]
    fn failed_stage_leaves_state_unchanged() {
        let mut y = Vector2::new(1.0, 2.0);
        let r = rk4_step(
            |t, y: &Vector2<f64>| {
                if t > 0.0 {
                    Err(SimError::Diverged("stage".into()))
                } else {
                    Ok(*y)
                }
            },
            0.0,
            0.1,
            &mut y,
        );
        assert!(r.is_err());
        assert_eq!(y, Vector2::new(1.0, 2.0));
    }
}
