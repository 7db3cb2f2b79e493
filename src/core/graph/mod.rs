//! Graph algorithms of the fault-tolerance mechanism: Prim (Algorithm 1) rebuilds the
//! communication tree, Hungarian (Algorithm 2) reassigns followers to formation slots.
//!
//! Both take dense matrices of `Option<f64>` (`None` = missing link / forbidden pair) and
//! validate everything before solving, so every error names the offending entry.

pub mod hungarian;
pub mod prim;

/// Largest magnitude accepted for a weight, cost or coordinate.
///
/// Far beyond any physical distance in metres, yet small enough that sums of a few thousand
/// terms (tree totals, assignment potentials, squared distances) cannot overflow `f64`.
pub const MAX_MAGNITUDE: f64 = 1e150;

/// Checks one numeric input value; `what` names it in the message ("weight", "cost", ...).
///
/// Returns the message to attach to the value's location when it is not acceptable.
pub(crate) fn check_value(value: f64, what: &str, nonnegative: bool) -> Result<(), String> {
    if value.is_nan() {
        Err(format!("{what} is NaN"))
    } else if value.is_infinite() {
        Err(format!(
            "{what} is infinite ({value}); use null for a missing entry"
        ))
    } else if value.abs() > MAX_MAGNITUDE {
        Err(format!(
            "{what} {value:e} is too large (the magnitude must be at most {MAX_MAGNITUDE:e})"
        ))
    } else if nonnegative && value < 0.0 {
        Err(format!("{what} is negative ({value})"))
    } else {
        Ok(())
    }
}

/// Formats a list of indices for an error message, eliding the middle of long lists.
pub(crate) fn index_list(indices: &[usize]) -> String {
    const SHOWN: usize = 10;
    let shown: Vec<String> = indices.iter().take(SHOWN).map(usize::to_string).collect();
    let mut text = shown.join(", ");
    if indices.len() > SHOWN {
        text.push_str(&format!(", ... ({} in all)", indices.len()));
    }
    text
}

/// "vertex 3" or "vertices 3, 7": the noun agrees with the length of the list.
pub(crate) fn counted(singular: &str, plural: &str, indices: &[usize]) -> String {
    let noun = if indices.len() == 1 { singular } else { plural };
    format!("{noun} {}", index_list(indices))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_index_lists_are_elided() {
        let many: Vec<usize> = (0..25).collect();
        assert_eq!(
            index_list(&many),
            "0, 1, 2, 3, 4, 5, 6, 7, 8, 9, ... (25 in all)"
        );
        assert_eq!(counted("vertex", "vertices", &[3]), "vertex 3");
        assert_eq!(counted("vertex", "vertices", &[3, 7]), "vertices 3, 7");
    }

    #[test]
    fn value_checks_name_the_problem() {
        assert_eq!(
            check_value(-1.0, "weight", true).unwrap_err(),
            "weight is negative (-1)"
        );
        assert!(check_value(-1.0, "cost", false).is_ok());
        assert_eq!(
            check_value(f64::NAN, "cost", false).unwrap_err(),
            "cost is NaN"
        );
        assert!(
            check_value(f64::INFINITY, "cost", false)
                .unwrap_err()
                .contains("infinite")
        );
        assert!(
            check_value(1e200, "cost", false)
                .unwrap_err()
                .contains("too large")
        );
        assert!(check_value(-0.0, "weight", true).is_ok());
    }
}
