//! Placeholder bench target; filled by the graph issue.
fn main() {}
