//! `auvswarm sweep plan|run`: a sweep spec expanded, validated and run on this machine.

use std::path::Path;

use anyhow::Context;

use crate::sweep::{Plan, SweepSpec};

/// Reads and expands a spec file; the error says which field or run is at fault.
pub fn load_plan(path: &Path) -> anyhow::Result<Plan> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let spec =
        SweepSpec::from_json(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let plan = Plan::new(spec).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    plan.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(plan)
}

/// The plan's count line and one line per run: index, seed, controller, swept values.
pub fn plan_listing(plan: &Plan) -> anyhow::Result<String> {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} runs: {} points × {} seeds × {} controllers ({}); spec sha256 {}",
        plan.runs(),
        plan.points(),
        plan.spec().seeds.len(),
        plan.controller_labels().len(),
        plan.controller_labels().join(", "),
        plan.hash()
    );
    let mut header = vec!["run".to_owned(), "seed".into(), "controller".into()];
    header.extend(plan.pointers().iter().map(|p| p.to_string()));
    let _ = writeln!(out, "{}", header.join("\t"));
    for i in 0..plan.runs() {
        let run = plan.run(i).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut cells = vec![run.index.to_string(), run.seed.to_string(), run.controller];
        cells.extend(run.values.iter().map(|v| v.to_string()));
        let _ = writeln!(out, "{}", cells.join("\t"));
    }
    Ok(out)
}

/// `auvswarm sweep plan SPEC`: prints the runs; exit 2 on a bad spec.
pub fn plan_command(path: &Path) -> i32 {
    match load_plan(path).and_then(|p| plan_listing(&p)) {
        Ok(listing) => {
            print!("{listing}");
            0
        }
        Err(e) => {
            eprintln!("sweep plan: {e:#}");
            super::EXIT_BAD_INPUT
        }
    }
}
