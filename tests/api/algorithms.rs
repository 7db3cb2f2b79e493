//! The standalone endpoints on the paper's matrices (MODEL.md section 6) and on problems
//! large enough to go to the blocking pool.

use serde_json::{Value, json};

use crate::helpers::spawn_app;

/// The request files in `api/examples/`, so the HTTP and CLI answers are checked on the
/// same inputs.
fn example(name: &str) -> Value {
    let path = format!("{}/api/examples/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}")))
        .unwrap()
}

fn s(x: f64) -> f64 {
    x.sqrt()
}

/// Paper, t = 20 s: leader and AUV-2..5 after AUV-1's communication loss; entry (2,5)
/// read as sqrt(73) (MODEL.md section 6: the printed sqrt(52) is a typo and changes nothing).
fn paper_comm_loss() -> Value {
    json!({"cost": [
        [0.0, 5.0, s(73.0), s(73.0), 12.0],
        [5.0, 0.0, 4.0, s(52.0), s(73.0)],
        [s(73.0), 4.0, 0.0, 6.0, 5.0],
        [s(73.0), s(52.0), 6.0, 0.0, 5.0],
        [12.0, s(73.0), 5.0, 5.0, 0.0],
    ]})
}

#[tokio::test]
async fn prim_on_the_paper_comm_loss_matrix_totals_19() {
    let app = spawn_app().await;
    let r = app
        .post_json("/v1/algorithms/prim", &paper_comm_loss())
        .await;
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.unwrap();
    // 0 -> AUV-2 (5), AUV-2 -> AUV-3 (4), AUV-3 -> AUV-5 (5), AUV-5 -> AUV-4 (5).
    assert_eq!(body["parent"], json!([null, 0, 1, 4, 2]));
    assert_eq!(
        body["edges"],
        json!([
            {"from": 0, "to": 1, "weight": 5.0},
            {"from": 1, "to": 2, "weight": 4.0},
            {"from": 2, "to": 4, "weight": 5.0},
            {"from": 4, "to": 3, "weight": 5.0},
        ])
    );
    assert!(
        (body["total"].as_f64().unwrap() - 19.0).abs() < 1e-12,
        "{body}"
    );
    assert!(body["solve_ms"].as_f64().unwrap() >= 0.0);
}

#[tokio::test]
async fn prim_on_the_paper_reconfigured_matrix_is_the_star_of_total_14() {
    let app = spawn_app().await;
    let cost = json!({"cost": [
        [0, 5, 4, 5, 8], [5, 0, 3, 6, 5], [4, 3, 0, 3, 4], [5, 6, 3, 0, 5], [8, 5, 4, 5, 0],
    ]});
    let body: Value = app
        .post_json("/v1/algorithms/prim", &cost)
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(body["parent"], json!([null, 2, 0, 2, 2]));
    assert_eq!(body["total"], 14.0);
}

#[tokio::test]
async fn hungarian_on_the_paper_matrix_costs_13() {
    let app = spawn_app().await;
    let request = json!({"cost": [
        [0.0, 3.0, 6.0, 5.0],
        [4.0, 5.0, s(52.0), 3.0],
        [s(52.0), 5.0, 4.0, 3.0],
        [s(73.0), 8.0, s(73.0), 4.0],
    ], "maximize": false});
    let r = app.post_json("/v1/algorithms/hungarian", &request).await;
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.unwrap();
    // AUV-2 -> slot 1, AUV-3 -> slot 2, AUV-4 -> slot 3, AUV-5 -> slot 4.
    assert_eq!(body["assignment"], json!([0, 1, 2, 3]));
    assert!(
        (body["total"].as_f64().unwrap() - 13.0).abs() < 1e-12,
        "{body}"
    );
}

#[tokio::test]
async fn the_example_files_are_answered_and_the_papers_give_its_totals() {
    let app = spawn_app().await;
    let dir = format!("{}/api/examples", env!("CARGO_MANIFEST_DIR"));
    let papers = [
        ("prim-paper-comm-loss.json", 19.0),
        ("prim-paper-new-formation.json", 14.0),
        ("hungarian-paper.json", 13.0),
    ];
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        let route = if name.starts_with("prim-") {
            "/v1/algorithms/prim"
        } else if name.starts_with("hungarian-") {
            "/v1/algorithms/hungarian"
        } else {
            continue;
        };
        let r = app.post_json(route, &example(&name)).await;
        assert_eq!(r.status(), 200, "{name}");
        let total = r.json::<Value>().await.unwrap()["total"].as_f64().unwrap();
        if let Some((_, expected)) = papers.iter().find(|(file, _)| *file == name) {
            assert!((total - expected).abs() < 1e-9, "{name}: {total}");
            seen += 1;
        }
    }
    assert_eq!(seen, papers.len(), "the paper's request files in {dir}");
}

#[tokio::test]
async fn large_problems_are_solved_off_the_io_threads_and_concurrently() {
    // 200 x 200 is past the inline threshold: these go to the blocking pool under permits.
    let app = spawn_app().await;
    let n = 200usize;
    // A deterministic matrix whose optimum is known: cost (i + j) mod n; the identity-like
    // assignment j = (n - i) mod n costs 0.
    let cost: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| ((i + j) % n) as f64).collect())
        .collect();
    let request = json!({"cost": cost});
    let positions: Vec<[f64; 3]> = (0..2000).map(|i| [i as f64, 0.0, 0.0]).collect();
    let prim = json!({"positions": positions});
    let mut calls = Vec::new();
    for i in 0..4 {
        let (app, request, prim) = (&app, &request, &prim);
        calls.push(async move {
            if i % 2 == 0 {
                app.post_json("/v1/algorithms/hungarian", request).await
            } else {
                app.post_json("/v1/algorithms/prim", prim).await
            }
        });
    }
    // Meanwhile the I/O threads still answer.
    let (results, health) =
        tokio::join!(futures_util::future::join_all(calls), app.get("/healthz"));
    assert_eq!(health.status(), 200);
    for (i, r) in results.into_iter().enumerate() {
        assert_eq!(r.status(), 200);
        let body: Value = r.json().await.unwrap();
        let expected = if i % 2 == 0 { 0.0 } else { 1999.0 };
        assert_eq!(body["total"], expected, "call {i}");
    }
    let metrics = app.get("/metrics").await.text().await.unwrap();
    assert!(
        metrics.contains(
            r#"auvswarm_algorithm_solve_duration_seconds_count{algorithm="hungarian"} 2"#
        ),
        "{metrics}"
    );
    assert!(
        metrics.contains(r#"auvswarm_algorithm_solve_duration_seconds_count{algorithm="prim"} 2"#),
        "{metrics}"
    );
}
