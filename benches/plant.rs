//! Placeholder bench target; filled by the plant issue.
fn main() {}
