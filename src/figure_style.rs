//! The look the run figures (`cli::plots`) and the sweep figures (`sweep::figures`) share: one
//! font, one palette and the axis padding, so a controller or a follower has the same colour
//! in every SVG the project writes.

/// Font family of every label.
pub const FONT: &str = "sans-serif";

/// Distinct colours for up to ten lines (followers, controllers), then they repeat: the
/// "tab10" palette, as RGB.
pub const PALETTE: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// The smallest and largest finite value, if any.
pub fn finite_range(v: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    v.filter(|x| x.is_finite()).fold(None, |acc, x| {
        Some(acc.map_or((x, x), |(lo, hi): (f64, f64)| (lo.min(x), hi.max(x))))
    })
}

/// A 5 % margin around a data range, and a unit-wide range around a constant.
pub fn pad(lo: f64, hi: f64) -> (f64, f64) {
    let d = hi - lo;
    if d > 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        (lo - 0.05 * d, hi + 0.05 * d)
    } else {
        let h = (0.1 * lo.abs()).max(0.5);
        (lo - h, hi + h)
    }
}
