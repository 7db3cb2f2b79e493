//! The sweep's figures: which figures a spec has, that they are well-formed SVG and the same
//! bytes for the same records, that they show the report's numbers (medians, bootstrap and
//! Wilson intervals), and that missing data (no runs, one run, a metric no run has, a
//! parameter that is not a number) draws a note instead of failing.

use auvswarm::sweep::figures::{Kind, catalogue, num, render};
use auvswarm::sweep::record::{Metrics, RunRecord};
use auvswarm::sweep::runner::write_outputs;
use auvswarm::sweep::stats;
use auvswarm::sweep::{Plan, SweepSpec, report};
use serde_json::{Value, json};

fn plan_of(spec: Value) -> Plan {
    Plan::new(SweepSpec::from_json(&spec.to_string()).unwrap()).unwrap()
}

/// Two controllers × 10 seeds over a 2 × 2 grid of /current/mu × /duration_s.
fn grid_plan() -> Plan {
    plan_of(json!({
        "name": "grid <&> test",
        "base": {"preset": "paper"}, "controllers": ["ppfntsmc", "ftitsmc"],
        "seeds": {"from": 1, "count": 10},
        "parameters": [
            {"pointer": "/current/mu", "values": [1.0, 2.0]},
            {"pointer": "/duration_s", "values": [10, 20]}
        ]
    }))
}

/// A record per run: ppfntsmc settles at 2 + seed/10 s and holds; ftitsmc settles at 3 s on
/// seeds up to 8 (held), never on 9 and 10 (violated). Metrics other than the settling time
/// and the exits stay null.
fn records(plan: &Plan) -> Vec<RunRecord> {
    (0..plan.runs())
        .map(|i| {
            let run = plan.run(i).unwrap();
            let ppf = run.controller == "ppfntsmc";
            let settled = ppf || run.seed <= 8;
            let settling = if ppf {
                2.0 + run.seed as f64 / 10.0
            } else {
                3.0
            };
            RunRecord {
                index: run.index,
                point: run.point,
                seed: run.seed,
                controller: run.controller.clone(),
                values: run.values.clone(),
                outcome: if settled { "held" } else { "violated" }.into(),
                reason: None,
                metrics: Metrics {
                    settling_time_s: settled.then_some(settling),
                    bound_exits: u64::from(!settled) * run.seed,
                    ..Metrics::default()
                },
                wall_time_s: 0.0,
                summary: None,
            }
        })
        .collect()
}

/// Every figure of the plan, drawn from `records`.
fn draw(plan: &Plan, records: &[RunRecord]) -> Vec<(String, String)> {
    let report = report::build(plan, records);
    catalogue(plan)
        .iter()
        .map(|f| (f.name.clone(), render(plan, records, &report, f)))
        .collect()
}

/// Checks XML 1.0 well-formedness as far as these figures use it: one root element, tags
/// nested and closed in order, attributes quoted and not repeated, `&` only in the five
/// predefined entities or a character reference, no `<` in text or attribute values.
fn assert_well_formed(name: &str, doc: &str) {
    fn check_text(name: &str, text: &str) {
        assert!(!text.contains('<'), "{name}: '<' in text {text:?}");
        let mut rest = text;
        while let Some(i) = rest.find('&') {
            let after = &rest[i + 1..];
            let end = after
                .find(';')
                .unwrap_or_else(|| panic!("{name}: '&' without ';' in {text:?}"));
            let entity = &after[..end];
            let ok = matches!(entity, "amp" | "lt" | "gt" | "quot" | "apos")
                || entity
                    .strip_prefix("#x")
                    .is_some_and(|h| !h.is_empty() && h.chars().all(|c| c.is_ascii_hexdigit()))
                || entity
                    .strip_prefix('#')
                    .is_some_and(|d| !d.is_empty() && d.chars().all(|c| c.is_ascii_digit()));
            assert!(ok, "{name}: unknown entity &{entity}; in {text:?}");
            rest = &after[end + 1..];
        }
    }
    let mut rest = doc;
    if let Some(r) = rest.strip_prefix("<?xml") {
        rest = &r[r.find("?>").expect("the declaration ends") + 2..];
    }
    let mut stack: Vec<&str> = Vec::new();
    let mut roots = 0;
    loop {
        let Some(open) = rest.find('<') else {
            assert!(rest.trim().is_empty(), "{name}: text after the root");
            break;
        };
        let text = &rest[..open];
        if stack.is_empty() {
            assert!(
                text.trim().is_empty(),
                "{name}: text outside the root: {text:?}"
            );
        }
        check_text(name, text);
        rest = &rest[open + 1..];
        let close = rest
            .find('>')
            .unwrap_or_else(|| panic!("{name}: unclosed tag"));
        let tag = &rest[..close];
        rest = &rest[close + 1..];
        if let Some(end) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop(),
                Some(end.trim()),
                "{name}: </{end}> out of order"
            );
            continue;
        }
        let empty = tag.ends_with('/');
        let body = tag.trim_end_matches('/');
        let element = body.split_whitespace().next().unwrap_or("");
        assert!(
            !element.is_empty()
                && element
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | ':' | '.')),
            "{name}: bad element name in <{tag}>"
        );
        let mut attrs = body[element.len()..].trim_start();
        let mut seen: Vec<&str> = Vec::new();
        while !attrs.is_empty() {
            let eq = attrs
                .find('=')
                .unwrap_or_else(|| panic!("{name}: attribute without value in <{tag}>"));
            let key = attrs[..eq].trim();
            assert!(!seen.contains(&key), "{name}: {key} twice in <{tag}>");
            seen.push(key);
            let value = attrs[eq + 1..]
                .strip_prefix('"')
                .unwrap_or_else(|| panic!("{name}: unquoted {key} in <{tag}>"));
            let end = value
                .find('"')
                .unwrap_or_else(|| panic!("{name}: unterminated {key}"));
            check_text(name, &value[..end]);
            attrs = value[end + 1..].trim_start();
        }
        if stack.is_empty() {
            roots += 1;
        }
        if !empty {
            stack.push(element);
        }
    }
    assert!(stack.is_empty(), "{name}: unclosed {stack:?}");
    assert_eq!(roots, 1, "{name}: one root element");
    assert!(
        doc.contains("<svg xmlns=\"http://www.w3.org/2000/svg\""),
        "{name}"
    );
}

#[test]
fn the_catalogue_follows_the_spec() {
    let names = |p: &Plan| -> Vec<String> { catalogue(p).into_iter().map(|f| f.name).collect() };
    assert_eq!(
        names(&grid_plan()),
        [
            "boxplots.svg",
            "vs-current-mu.svg",
            "vs-duration_s.svg",
            "success-heatmap.svg"
        ]
    );
    let one = plan_of(json!({
        "base": {"preset": "paper"}, "seeds": [1],
        "parameters": [{"pointer": "/current/mu", "values": [1.0, 2.0]}]
    }));
    assert_eq!(names(&one), ["boxplots.svg", "vs-current-mu.svg"]);
    // Two parameters zipped are not a grid: no heat map.
    let zip = plan_of(json!({
        "base": {"preset": "paper"}, "seeds": [1], "combine": "zip",
        "parameters": [
            {"pointer": "/current/mu", "values": [1.0, 2.0]},
            {"pointer": "/duration_s", "values": [10, 20]}
        ]
    }));
    assert!(!names(&zip).contains(&"success-heatmap.svg".to_string()));
    // Pointers that slug alike get the parameter's index.
    let alike = plan_of(json!({
        "base": {"preset": "paper"}, "seeds": [1],
        "parameters": [
            {"pointer": "/current/mu", "values": [1.0]},
            {"pointer": "/current-mu", "values": [2.0]}
        ]
    }));
    assert_eq!(
        names(&alike),
        [
            "boxplots.svg",
            "vs-current-mu.svg",
            "vs-current-mu-1.svg",
            "success-heatmap.svg"
        ]
    );
    let none = plan_of(json!({"base": {"preset": "paper"}, "seeds": [1]}));
    let c = catalogue(&none);
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].kind, Kind::BoxPlots);
}

#[test]
fn figures_are_well_formed_and_the_same_bytes_for_the_same_records() {
    let plan = grid_plan();
    let recs = records(&plan);
    let a = draw(&plan, &recs);
    let b = draw(&plan, &recs.clone());
    assert_eq!(a, b);
    for (name, svg) in &a {
        assert_well_formed(name, svg);
    }
    // The spec's name is escaped, not written raw.
    assert!(a[0].1.contains("grid &lt;&amp;&gt; test"));
    // Other records give other bytes.
    let mut other = recs.clone();
    other[0].metrics.settling_time_s = Some(9.0);
    assert_ne!(draw(&plan, &other)[0].1, a[0].1);

    // write_outputs writes the catalogue into figures/, the same bytes in two directories.
    let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    write_outputs(d1.path(), &plan, &recs).unwrap();
    write_outputs(d2.path(), &plan, &recs).unwrap();
    for (name, svg) in &a {
        let f1 = std::fs::read_to_string(d1.path().join("figures").join(name)).unwrap();
        let f2 = std::fs::read_to_string(d2.path().join("figures").join(name)).unwrap();
        assert_eq!(&f1, svg, "{name}");
        assert_eq!(f1, f2, "{name}");
    }
    let listed = std::fs::read_dir(d1.path().join("figures"))
        .unwrap()
        .count();
    assert_eq!(listed, a.len(), "no temporary files left behind");
}

#[test]
fn the_figures_show_the_reports_numbers() {
    let plan = grid_plan();
    let recs = records(&plan);
    let rep = report::build(&plan, &recs);
    let figs = draw(&plan, &recs);
    let get = |n: &str| &figs.iter().find(|(name, _)| name == n).unwrap().1;

    // Box plot over every run of a controller: ppfntsmc's 40 settling times are 2.1..3.0 s,
    // each seed at four points: quartiles of type 8 by hand (h = (n + 1/3) p + 1/3).
    let mut xs: Vec<f64> = recs
        .iter()
        .filter(|r| r.controller == "ppfntsmc")
        .filter_map(|r| r.metrics.settling_time_s)
        .collect();
    xs.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let h = (xs.len() as f64 + 1.0 / 3.0) * p + 1.0 / 3.0;
        let k = (h.floor() as usize).clamp(1, xs.len());
        let lo = xs[k - 1];
        let hi = xs[k.min(xs.len() - 1)];
        lo + (h - h.floor()) * (hi - lo)
    };
    let tip = format!(
        "ppfntsmc: n = 40, median {}, quartiles [{}, {}], whiskers [2.1, 3], 0 beyond",
        num(q(0.5)),
        num(q(0.25)),
        num(q(0.75))
    );
    assert!(get("boxplots.svg").contains(&tip), "{tip}");
    // ftitsmc's exits: 0 on 32 runs, 9 and 10 on 8: the box is [0, 0], 9 and 10 lie beyond.
    assert!(
        get("boxplots.svg")
            .contains("ftitsmc: n = 40, median 0, quartiles [0, 0], whiskers [0, 0], 8 beyond"),
        "{}",
        get("boxplots.svg")
    );

    // Against /current/mu: each value holds two points (/duration_s 10 and 20), so the
    // interval is the pooled bootstrap; ppfntsmc's pooled median is 2.55 s.
    assert!(get("vs-current-mu.svg").contains("ppfntsmc: /current/mu = 1, median 2.55 ["));

    // One swept value per point: the band is the report's own interval.
    let single = plan_of(json!({
        "base": {"preset": "paper"}, "controllers": ["ppfntsmc", "ftitsmc"],
        "seeds": {"from": 1, "count": 10},
        "parameters": [{"pointer": "/current/mu", "values": [1.0, 2.0]}]
    }));
    let srecs = records(&single);
    let srep = report::build(&single, &srecs);
    let vs = render(&single, &srecs, &srep, &catalogue(&single)[1]);
    for g in &srep.groups {
        let d = g.metrics["settling_time_s"].as_ref().unwrap();
        let want = format!(
            "{}: /current/mu = {}, median {} [{}, {}], n = {}",
            g.controller,
            num(g.parameters["/current/mu"].as_f64().unwrap()),
            num(d.p50),
            num(d.median_ci95.0),
            num(d.median_ci95.1),
            d.n
        );
        assert!(vs.contains(&want), "{want}");
    }

    // Heat map: ftitsmc held on 8 of 10 seeds in every cell; the tooltip has Wilson's interval.
    let (lo, hi) = stats::wilson(8, 10, stats::z95()).unwrap();
    let cell = format!(
        "ftitsmc, /current/mu = 2, /duration_s = 20: 8 of 10 held, success rate 0.800, Wilson 95 % [{lo:.3}, {hi:.3}]"
    );
    let heat = get("success-heatmap.svg");
    assert!(heat.contains(&cell), "{cell}");
    assert_eq!(heat.matches(">0.80</text>").count(), 4);
    assert_eq!(heat.matches(">1.00</text>").count(), 4);
    assert_eq!(rep.groups.len(), 8);
}

#[test]
fn missing_data_draws_notes_not_panics() {
    let plan = grid_plan();
    // No runs at all.
    for (name, svg) in draw(&plan, &[]) {
        assert_well_formed(&name, &svg);
        assert!(
            svg.contains("no run") || svg.contains("no runs finished yet"),
            "{name}"
        );
    }
    // One run.
    let recs = records(&plan);
    for (name, svg) in draw(&plan, &recs[..1]) {
        assert_well_formed(&name, &svg);
    }
    // Every run failed: every metric but the counts is null.
    let failed: Vec<RunRecord> = recs
        .iter()
        .map(|r| RunRecord {
            outcome: "failed".into(),
            metrics: Metrics::default(),
            ..r.clone()
        })
        .collect();
    let figs = draw(&plan, &failed);
    for (name, svg) in &figs {
        assert_well_formed(name, svg);
    }
    assert!(figs[0].1.contains("no run has settling_time_s"));
    assert!(figs[3].1.contains(">0.00</text>"));

    // Values that are not numbers (a whole object swept at a pointer, a name): the records
    // say what the runs wrote, whatever the plan's parameters were.
    let odd = grid_plan();
    let orecs: Vec<RunRecord> = records(&odd)
        .into_iter()
        .map(|mut r| {
            r.values[0] = if r.point % 2 == 0 {
                Value::Null
            } else {
                json!({"kind": "none"})
            };
            if r.point >= 2 {
                r.values[1] = json!("long");
            }
            r
        })
        .collect();
    let ofigs = draw(&odd, &orecs);
    for (name, svg) in &ofigs {
        assert_well_formed(name, svg);
    }
    let by = |n: &str| &ofigs.iter().find(|(name, _)| name == n).unwrap().1;
    assert!(by("vs-current-mu.svg").contains("no run with a numeric /current/mu"));
    assert!(
        by("vs-duration_s.svg").contains("Left out: 40 runs whose /duration_s is not a number.")
    );
    assert!(by("vs-duration_s.svg").contains("/duration_s = 10, median"));
    // The heat map labels the cells with the values' JSON.
    assert!(by("success-heatmap.svg").contains("{&quot;kind&quot;:&quot;none&quot;}"));
    assert!(by("success-heatmap.svg").contains(">long</text>"));
}

#[test]
fn outliers_are_drawn_once_per_half_pixel() {
    // 4000 runs with a heavy tail: 500 outliers, fewer circles.
    let plan = plan_of(json!({
        "base": {"preset": "paper"}, "seeds": {"from": 1, "count": 4000}
    }));
    let recs: Vec<RunRecord> = (0..plan.runs())
        .map(|i| {
            let run = plan.run(i).unwrap();
            let u = (i as f64 + 0.5) / plan.runs() as f64;
            RunRecord {
                index: run.index,
                point: run.point,
                seed: run.seed,
                controller: run.controller.clone(),
                values: run.values.clone(),
                outcome: "held".into(),
                reason: None,
                metrics: Metrics {
                    // Pareto-like: 1 / (1 - u).
                    settling_time_s: Some(1.0 / (1.0 - u)),
                    ..Metrics::default()
                },
                wall_time_s: 0.0,
                summary: None,
            }
        })
        .collect();
    let report = report::build(&plan, &recs);
    let svg = render(&plan, &recs, &report, &catalogue(&plan)[0]);
    assert_well_formed("boxplots.svg", &svg);
    let circles = svg.matches("<circle").count();
    assert!(circles > 10 && circles < 500, "{circles} circles");
    assert!(svg.contains(", 500 beyond"), "{svg}");
}
