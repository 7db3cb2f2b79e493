//! The store: sessions survive a restart of the server on the same data directory. Ended
//! ones serve byte-identical results; paused and running ones come back where they were and,
//! run to the end, match an uninterrupted run with the same events; deleted ones stay
//! deleted; a store the server cannot trust stops it and is left as it was.

use std::path::Path;

use auvswarm::api::AppState;
use auvswarm::config::Config;
use serde_json::{Value, json};

use crate::helpers::{TestApp, spawn_with_state};
use crate::sessions::{control, create, get_json, id_of, paper_scenario, post_ok, wait_for};

fn stored(dir: &Path) -> Config {
    Config {
        data_dir: dir.to_path_buf(),
        ephemeral: false,
        ..Config::default()
    }
}

async fn start(dir: &Path) -> TestApp {
    spawn_with_state(AppState::open(stored(dir)).expect("the store opens")).await
}

/// DELETE the session; the status.
async fn delete(app: &TestApp, id: &str) -> u16 {
    let url = app.url(&format!("/v1/sessions/{id}"));
    app.client
        .delete(url)
        .send()
        .await
        .unwrap()
        .status()
        .as_u16()
}

async fn bytes(app: &TestApp, path: &str) -> Vec<u8> {
    let r = app.get(path).await;
    assert_eq!(r.status(), 200, "{path}");
    r.bytes().await.unwrap().to_vec()
}

/// Everything a finished session serves, byte for byte.
async fn results(app: &TestApp, id: &str) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for part in [
        "",
        "/summary",
        "/events",
        "/telemetry",
        "/telemetry?format=csv",
        "/export",
        "/recording.mcap",
        "/topology",
    ] {
        let path = format!("/v1/sessions/{id}{part}");
        let body = bytes(app, &path).await;
        out.push((path, body));
    }
    out
}

/// A short paper run with events injected three ways: before the start (scheduled), while
/// paused (now) and a formation change through the assignment route.
async fn session_with_events(app: &TestApp) -> String {
    let scenario = paper_scenario(app, 8.0, true).await;
    let id = id_of(
        &create(
            app,
            &json!({"scenario": scenario, "mode": "fast", "autostart": false}),
        )
        .await,
    );
    let events = format!("/v1/sessions/{id}/events");
    post_ok(
        app,
        &events,
        &json!({"kind": "comm_loss", "vehicle": 4, "at": 5.0}),
    )
    .await;
    let r = control(app, &id, json!({"action": "step", "steps": 150})).await;
    assert_eq!(r.status(), 200);
    post_ok(app, &events, &json!({"kind": "clear_fault", "vehicle": 1})).await;
    post_ok(
        app,
        &events,
        &json!({"kind": "recompute_topology", "at": 2.5}),
    )
    .await;
    id
}

#[tokio::test]
async fn ended_sessions_come_back_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let app = start(dir.path()).await;
    let id = session_with_events(&app).await;
    assert_eq!(
        control(&app, &id, json!({"action": "resume"}))
            .await
            .status(),
        200
    );
    wait_for(&app, &id, &["finished"]).await;
    let before = results(&app, &id).await;
    let list_before = bytes(&app, "/v1/sessions").await;
    app.shutdown().await.unwrap();

    let app = start(dir.path()).await;
    // Listed from the store alone, before anything rebuilds it.
    assert_eq!(bytes(&app, "/v1/sessions").await, list_before);
    let after = results(&app, &id).await;
    // What the store kept at the end is what the server serves (and what a rebuild is
    // checked against).
    let (summary, events): (String, String) =
        rusqlite::Connection::open(dir.path().join(auvswarm::session::DATABASE_FILE))
            .unwrap()
            .query_row(
                "SELECT summary, events FROM sessions WHERE id = ?1",
                [&id],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .unwrap();
    let served: Value = serde_json::from_slice(&after[1].1).unwrap();
    let stored: Value = serde_json::from_str(&summary).unwrap();
    assert_eq!(served["summary"], stored);
    let served: Value = serde_json::from_slice(&after[2].1).unwrap();
    let stored: Value = serde_json::from_str(&events).unwrap();
    assert_eq!(served["events"], stored["applied"]);
    assert_eq!(served["pending"], stored["pending"]);
    for ((path, a), (_, b)) in before.iter().zip(&after) {
        assert!(
            a == b,
            "{path} differs after the restart:\n{}\n{}",
            String::from_utf8_lossy(&a[..a.len().min(400)]),
            String::from_utf8_lossy(&b[..b.len().min(400)])
        );
    }
    app.shutdown().await.unwrap();
}

#[tokio::test]
async fn paused_and_running_sessions_resume_where_they_were() {
    let dir = tempfile::tempdir().unwrap();
    let app = start(dir.path()).await;
    let paused = session_with_events(&app).await;
    // A real-time session, stopped by the restart mid-run.
    let scenario = paper_scenario(&app, 6.0, true).await;
    let running = id_of(
        &create(
            &app,
            &json!({"scenario": scenario, "mode": {"kind": "realtime", "speed": 4}}),
        )
        .await,
    );
    let r = app
        .post_json(
            &format!("/v1/sessions/{running}/events"),
            &json!({"kind": "actuator_fault", "vehicle": 2, "health": [0.5, 1, 1, 1, 1, 1]}),
        )
        .await;
    assert_eq!(r.status(), 200);
    let accepted: Value = r.json().await.unwrap();
    let accepted_step = accepted["step"].as_u64().unwrap();
    app.shutdown().await.unwrap();

    let app = start(dir.path()).await;
    let p = get_json(&app, &format!("/v1/sessions/{paused}")).await;
    assert_eq!(p["session"]["state"], "paused");
    assert_eq!(p["session"]["step"], 150);
    let r = get_json(&app, &format!("/v1/sessions/{running}")).await;
    assert_eq!(r["session"]["state"], "paused", "{r}");
    assert!(r["session"]["step"].as_u64().unwrap() >= accepted_step);
    // Rebuilt on demand: its state is the one recorded.
    let state = get_json(&app, &format!("/v1/sessions/{paused}/state")).await;
    assert_eq!(state["state"]["step"], 150, "{state}");

    for id in [&paused, &running] {
        assert_eq!(
            control(&app, id, json!({"action": "resume"}))
                .await
                .status(),
            200
        );
        if id == &running {
            let r = control(&app, id, json!({"action": "speed", "speed": 1000})).await;
            assert_eq!(r.status(), 200);
        }
        wait_for(&app, id, &["finished"]).await;
        // An uninterrupted run with the same events: the export, replayed.
        let export = get_json(&app, &format!("/v1/sessions/{id}/export")).await;
        let mut export = export;
        export["mode"] = json!("fast");
        let fresh = id_of(&create(&app, &export).await);
        wait_for(&app, &fresh, &["finished"]).await;
        for part in ["/telemetry?format=csv", "/events"] {
            let a = bytes(&app, &format!("/v1/sessions/{id}{part}")).await;
            let b = bytes(&app, &format!("/v1/sessions/{fresh}{part}")).await;
            assert!(
                a == b,
                "{part} of recovered session {id} differs from a fresh run"
            );
        }
    }
    app.shutdown().await.unwrap();
}

#[tokio::test]
async fn deleted_sessions_stay_deleted_and_new_ids_follow_the_old_ones() {
    let dir = tempfile::tempdir().unwrap();
    let app = start(dir.path()).await;
    let scenario = paper_scenario(&app, 2.0, false).await;
    let body = json!({"scenario": scenario, "mode": "fast", "autostart": false});
    let kept = id_of(&create(&app, &body).await);
    let gone = id_of(&create(&app, &body).await);
    assert_eq!(delete(&app, &gone).await, 204);
    app.shutdown().await.unwrap();

    let app = start(dir.path()).await;
    assert_eq!(app.get(&format!("/v1/sessions/{gone}")).await.status(), 404);
    let later = id_of(&create(&app, &body).await);
    let list = get_json(&app, "/v1/sessions").await;
    let ids: Vec<&str> = list["sessions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, [kept.as_str(), later.as_str()], "creation order kept");
    let s = get_json(&app, &format!("/v1/sessions/{kept}")).await;
    assert_eq!(s["session"]["state"], "created");
    // A dormant session deleted without being rebuilt.
    assert_eq!(delete(&app, &kept).await, 204);
    app.shutdown().await.unwrap();
    let app = start(dir.path()).await;
    let list = get_json(&app, "/v1/sessions").await;
    assert_eq!(list["sessions"].as_array().unwrap().len(), 1, "{list}");
    app.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_store_the_server_cannot_trust_stops_it_untouched() {
    // A newer schema.
    let dir = tempfile::tempdir().unwrap();
    drop(AppState::open(stored(dir.path())).unwrap());
    let db = dir.path().join(auvswarm::session::DATABASE_FILE);
    {
        let c = rusqlite::Connection::open(&db).unwrap();
        c.pragma_update(None, "user_version", 99).unwrap();
    }
    let before = std::fs::read(&db).unwrap();
    let e = AppState::open(stored(dir.path())).err().expect("refused");
    let msg = e.to_string();
    assert!(
        msg.contains("schema version 99") && msg.contains("newer"),
        "{msg}"
    );
    assert_eq!(std::fs::read(&db).unwrap(), before, "left untouched");

    // Not a database at all.
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join(auvswarm::session::DATABASE_FILE);
    let junk = vec![0x5au8; 8192];
    std::fs::write(&db, &junk).unwrap();
    let e = AppState::open(stored(dir.path())).err().expect("refused");
    let msg = e.to_string();
    assert!(msg.contains("left untouched"), "{msg}");
    assert_eq!(std::fs::read(&db).unwrap(), junk);

    // Held by another server.
    let dir = tempfile::tempdir().unwrap();
    let first = AppState::open(stored(dir.path())).unwrap();
    let e = AppState::open(stored(dir.path())).err().expect("refused");
    assert!(e.to_string().contains("another auvswarm server"), "{e}");
    drop(first);
}

/// The bytes a paper run of `duration_s` reserves: one row per follower per sample, in a
/// buffer that doubles as it grows.
fn paper_reservation(duration_s: f64) -> u64 {
    let samples = (duration_s / 0.01).round() as u64 + 1;
    (samples * 5).next_power_of_two() * auvswarm::session::TELEMETRY_ROW_BYTES
}

fn metric(text: &str, name: &str) -> f64 {
    text.lines()
        .find(|l| l.starts_with(name) && l[name.len()..].starts_with(' '))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no metric {name} in\n{text}"))
}

#[tokio::test]
async fn the_telemetry_budget_holds_unloading_ended_sessions_first() {
    let dir = tempfile::tempdir().unwrap();
    let unit = paper_reservation(2.0);
    let config = Config {
        // Room for two such sessions, not three.
        max_telemetry_bytes: unit * 5 / 2,
        ..stored(dir.path())
    };
    let app = spawn_with_state(AppState::open(config).unwrap()).await;
    let scenario = paper_scenario(&app, 2.0, false).await;
    let fast = json!({"scenario": scenario, "mode": "fast"});
    let held = json!({"scenario": scenario, "mode": "fast", "autostart": false});
    let ended = id_of(&create(&app, &fast).await);
    wait_for(&app, &ended, &["finished"]).await;
    let summary = bytes(&app, &format!("/v1/sessions/{ended}/summary")).await;
    // A session larger than the whole budget is refused without unloading the ended one.
    let long = paper_scenario(&app, 30.0, false).await;
    let r = app
        .post_json("/v1/sessions", &json!({"scenario": long, "mode": "fast"}))
        .await;
    assert_eq!(r.status(), 429);
    let body: Value = r.json().await.unwrap();
    let msg = body["error"]["message"].as_str().unwrap();
    assert!(
        msg.contains("more than the server's whole telemetry budget"),
        "{msg}"
    );
    let m = app.get("/metrics").await.text().await.unwrap();
    assert_eq!(metric(&m, "auvswarm_sessions_unloaded_total"), 0.0, "{m}");
    let a = id_of(&create(&app, &held).await);
    // No room for a third: the ended one nobody reads goes back to the store.
    let b = id_of(&create(&app, &held).await);
    let m = app.get("/metrics").await.text().await.unwrap();
    assert_eq!(metric(&m, "auvswarm_sessions_unloaded_total"), 1.0, "{m}");
    assert_eq!(
        metric(&m, "auvswarm_telemetry_reserved_bytes"),
        (2 * unit) as f64
    );
    assert_eq!(
        metric(&m, "auvswarm_telemetry_budget_bytes"),
        (unit * 5 / 2) as f64
    );
    // Two held sessions fill it: the next is refused, with the numbers and a retry time.
    let r = app.post_json("/v1/sessions", &held).await;
    assert_eq!(r.status(), 429);
    assert_eq!(r.headers()["retry-after"], "5");
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["error"]["code"], "too_many_requests");
    let msg = body["error"]["message"].as_str().unwrap();
    assert!(
        msg.contains("telemetry budget") && msg.contains("2 loaded sessions"),
        "{msg}"
    );
    // The unloaded one is still listed, and rebuilding it needs room too.
    let s = get_json(&app, &format!("/v1/sessions/{ended}")).await;
    assert_eq!(s["session"]["state"], "finished");
    let r = app.get(&format!("/v1/sessions/{ended}/summary")).await;
    assert_eq!(r.status(), 429);
    assert_eq!(delete(&app, &b).await, 204);
    // Room again: rebuilt by replay, the same bytes as before it was unloaded.
    assert_eq!(
        bytes(&app, &format!("/v1/sessions/{ended}/summary")).await,
        summary
    );
    let _ = a;
    app.shutdown().await.unwrap();
}

#[tokio::test]
async fn an_ephemeral_server_refuses_what_does_not_fit() {
    let unit = paper_reservation(2.0);
    let config = Config {
        max_telemetry_bytes: unit * 3 / 2,
        ..Config::default()
    };
    let app = crate::helpers::spawn_with(config).await;
    let scenario = paper_scenario(&app, 2.0, false).await;
    let fast = json!({"scenario": scenario, "mode": "fast"});
    let first = id_of(&create(&app, &fast).await);
    wait_for(&app, &first, &["finished"]).await;
    // Without a store an ended session cannot be unloaded: it holds its share until deleted.
    let r = app.post_json("/v1/sessions", &fast).await;
    assert_eq!(r.status(), 429);
    assert_eq!(delete(&app, &first).await, 204);
    create(&app, &fast).await;
    app.shutdown().await.unwrap();
}

#[tokio::test]
async fn retention_expires_ended_sessions_and_idle_ones_are_unloaded() {
    let dir = tempfile::tempdir().unwrap();
    let config = Config {
        retain_finished: "1".parse().unwrap(),
        unload_idle_secs: 0.0,
        ..stored(dir.path())
    };
    let state = AppState::open(config.clone()).unwrap();
    let app = spawn_with_state(state.clone()).await;
    let scenario = paper_scenario(&app, 2.0, false).await;
    let fast = json!({"scenario": scenario, "mode": "fast"});
    let older = id_of(&create(&app, &fast).await);
    wait_for(&app, &older, &["finished"]).await;
    state.sessions().housekeep();
    // Ended times are noted to the millisecond: the second must end later.
    tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    let newer = id_of(&create(&app, &fast).await);
    wait_for(&app, &newer, &["finished"]).await;
    let export = bytes(&app, &format!("/v1/sessions/{newer}/export")).await;
    state.sessions().housekeep();
    assert_eq!(
        app.get(&format!("/v1/sessions/{older}")).await.status(),
        404
    );
    let m = app.get("/metrics").await.text().await.unwrap();
    assert_eq!(metric(&m, "auvswarm_sessions_expired_total"), 1.0, "{m}");
    // The newer one, unread since, was unloaded; it answers as before.
    assert!(metric(&m, "auvswarm_sessions_unloaded_total") >= 1.0, "{m}");
    assert_eq!(
        bytes(&app, &format!("/v1/sessions/{newer}/export")).await,
        export
    );
    drop(state);
    app.shutdown().await.unwrap();
    // Expired from the store too.
    let app = start(dir.path()).await;
    let list = get_json(&app, "/v1/sessions").await;
    assert_eq!(list["sessions"].as_array().unwrap().len(), 1, "{list}");
    assert_eq!(list["sessions"][0]["id"], newer.as_str());
    app.shutdown().await.unwrap();
}

#[test]
fn retention_is_written_as_a_count_an_age_or_forever() {
    use auvswarm::session::Retention;
    assert_eq!("forever".parse::<Retention>(), Ok(Retention::Forever));
    assert_eq!("500".parse::<Retention>(), Ok(Retention::Count(500)));
    assert_eq!("90s".parse::<Retention>(), Ok(Retention::Age(90.0)));
    assert_eq!("1.5h".parse::<Retention>(), Ok(Retention::Age(5400.0)));
    assert_eq!("7d".parse::<Retention>(), Ok(Retention::Age(604_800.0)));
    for bad in ["", "d", "-1d", "3w", "1e999s"] {
        let e = bad.parse::<Retention>().unwrap_err();
        assert!(e.contains("forever"), "{bad}: {e}");
    }
}

#[tokio::test]
async fn rows_beyond_the_window_spill_to_disk_and_download_whole() {
    let dir = tempfile::tempdir().unwrap();
    // A window of 300 rows: a 3 s paper run records 1500.
    let small = Config {
        max_samples_kept: 300,
        ..stored(dir.path())
    };
    let app = spawn_with_state(AppState::open(small).unwrap()).await;
    let whole = crate::helpers::spawn_app().await;
    let scenario = paper_scenario(&app, 3.0, true).await;
    let body = json!({"scenario": scenario, "mode": "fast"});
    let spilled = id_of(&create(&app, &body).await);
    let kept = id_of(&create(&whole, &body).await);
    wait_for(&app, &spilled, &["finished"]).await;
    wait_for(&whole, &kept, &["finished"]).await;
    for query in [
        "",
        "?format=csv",
        "?from=0.5&to=2.25",
        "?from=2.9",
        "?to=0.3&vehicles=2,4",
        "?every=7&format=csv",
        "?vehicles=5&from=1",
    ] {
        let a = bytes(&app, &format!("/v1/sessions/{spilled}/telemetry{query}")).await;
        let b = bytes(&whole, &format!("/v1/sessions/{kept}/telemetry{query}")).await;
        assert!(
            a == b,
            "telemetry{query}: spilled rows differ from kept ones"
        );
    }
    // The recordings differ in their metadata only (the scenario carries its window), so
    // they are compared by what they hold.
    let a = bytes(&app, &format!("/v1/sessions/{spilled}/recording.mcap")).await;
    let b = bytes(&whole, &format!("/v1/sessions/{kept}/recording.mcap")).await;
    let (a, b) = (
        crate::recording::reader::read(&a),
        crate::recording::reader::read(&b),
    );
    for topic in ["/auvswarm/state", "/auvswarm/control", "/auvswarm/events"] {
        assert_eq!(a.count(topic), b.count(topic), "{topic}");
    }
    assert_eq!(
        a.count("/auvswarm/state"),
        1500,
        "five followers, 300 samples"
    );
    // The spill has no name: the scratch space holds nothing a crash could leave behind.
    let scratch = dir.path().join("scratch");
    let left = std::fs::read_dir(&scratch).map_or(0, |d| d.count());
    assert_eq!(left, 0);
    app.shutdown().await.unwrap();
    whole.shutdown().await.unwrap();
}
