//! The dashboard: `/` is HTML whose every script, style and module import is served with
//! its type, the served bytes are the files in `assets/`, caching revalidates by ETag,
//! unknown assets are the 404 envelope, and none of it needs the token.

use std::collections::BTreeSet;

use auvswarm::api::dashboard::{ASSETS, VENDOR};
use auvswarm::config::Config;

use crate::contract::spec;
use crate::helpers::{TestApp, assert_error, spawn_app, spawn_with};

const TOKEN: &str = "dash-s3cret";

fn content_type(r: &reqwest::Response) -> String {
    r.headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_owned()
}

/// Every `attr="..."` value in `text` (a minimal scan; the page is ours and regular).
fn attr_values(text: &str, attr: &str) -> Vec<String> {
    let needle = format!("{attr}=\"");
    text.match_indices(&needle)
        .map(|(i, _)| {
            let rest = &text[i + needle.len()..];
            rest[..rest.find('"').expect("closing quote")].to_owned()
        })
        .collect()
}

/// The specifiers of the static `import ... from '...'` statements of a module.
fn imports(js: &str) -> Vec<String> {
    js.match_indices(" from '")
        .map(|(i, _)| {
            let rest = &js[i + " from '".len()..];
            rest[..rest.find('\'').expect("closing quote")].to_owned()
        })
        .collect()
}

/// Resolves a relative URL against a base path (both absolute paths on this server).
fn resolve(base: &str, rel: &str) -> String {
    let mut parts: Vec<&str> = base.split('/').collect();
    parts.pop(); // the base's file name
    for seg in rel.split('/') {
        match seg {
            "." => {}
            ".." => {
                parts.pop();
            }
            s => parts.push(s),
        }
    }
    parts.join("/")
}

/// The page, then every asset it references and every module those import, transitively;
/// returns the paths fetched, each checked for status and type.
async fn crawl(app: &TestApp) -> BTreeSet<String> {
    let r = app.get("/").await;
    assert_eq!(r.status(), 200);
    assert_eq!(content_type(&r), "text/html; charset=utf-8");
    let html = r.text().await.unwrap();
    assert!(html.starts_with("<!doctype html>"));
    let mut todo: Vec<String> = attr_values(&html, "src")
        .into_iter()
        .chain(attr_values(&html, "href"))
        // `data:` URLs (the empty favicon) need no request.
        .filter(|p| !p.starts_with("data:"))
        .map(|p| resolve("/", &p))
        .collect();
    // The import map's target for the bare `three` the addons import.
    let map_start = html.find("\"three\": \"").expect("an import map for three") + 10;
    let target = &html[map_start..map_start + html[map_start..].find('"').unwrap()];
    todo.push(resolve("/", target));
    let mut seen = BTreeSet::new();
    while let Some(path) = todo.pop() {
        if !seen.insert(path.clone()) {
            continue;
        }
        let r = app.get(&path).await;
        assert_eq!(r.status(), 200, "{path}");
        let ty = content_type(&r);
        let body = r.text().await.unwrap();
        if path.ends_with(".js") {
            assert_eq!(ty, "text/javascript; charset=utf-8", "{path}");
            for spec in imports(&body) {
                if spec.starts_with('.') {
                    todo.push(resolve(&path, &spec));
                } else {
                    assert_eq!(spec, "three", "{path}: bare import the map does not cover");
                }
            }
        } else if path.ends_with(".css") {
            assert_eq!(ty, "text/css; charset=utf-8", "{path}");
        } else {
            panic!("unexpected asset type: {path}");
        }
    }
    seen
}

#[tokio::test]
async fn the_page_and_everything_it_loads_is_served_with_its_type() {
    let app = spawn_app().await;
    let seen = crawl(&app).await;
    for expected in [
        "/assets/app.js",
        "/assets/api.js",
        "/assets/view3d.js",
        "/assets/plots.js",
        "/assets/style.css",
        "/assets/sweeps.js",
        "/assets/vendor/three.module.min.js",
        "/assets/vendor/OrbitControls.js",
        "/assets/vendor/uPlot.iife.min.js",
        "/assets/vendor/uPlot.min.css",
    ] {
        assert!(
            seen.contains(expected),
            "{expected} not reached from /: {seen:?}"
        );
    }
}

#[tokio::test]
async fn the_served_bytes_are_the_files_in_assets() {
    let app = spawn_app().await;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/assets");
    for (url, file) in [
        ("/", "index.html"),
        ("/assets/app.js", "app.js"),
        ("/assets/style.css", "style.css"),
        ("/assets/vendor/uPlot.min.css", "vendor/uPlot.min.css"),
        (
            "/assets/vendor/three.module.min.js",
            "vendor/three.module.min.js",
        ),
    ] {
        let body = app.get(url).await.bytes().await.unwrap();
        let on_disk = std::fs::read(format!("{root}/{file}")).unwrap();
        assert!(body == on_disk, "{url} differs from assets/{file}");
    }
}

#[tokio::test]
async fn assets_revalidate_by_etag() {
    let app = spawn_app().await;
    for path in ["/", "/assets/app.js", "/assets/vendor/uPlot.iife.min.js"] {
        let r = app.get(path).await;
        assert_eq!(r.headers()["cache-control"], "no-cache", "{path}");
        assert_eq!(r.headers()["x-content-type-options"], "nosniff", "{path}");
        let etag = r.headers()["etag"].to_str().unwrap().to_owned();
        assert!(etag.starts_with('"') && etag.ends_with('"'), "{etag}");
        let again = app
            .client
            .get(app.url(path))
            .header("if-none-match", &etag)
            .send()
            .await
            .unwrap();
        assert_eq!(again.status(), 304, "{path}");
        assert!(again.bytes().await.unwrap().is_empty());
        let stale = app
            .client
            .get(app.url(path))
            .header("if-none-match", "\"0-0\"")
            .send()
            .await
            .unwrap();
        assert_eq!(stale.status(), 200, "{path}");
    }
    // Different files, different tags.
    let a = app.get("/assets/app.js").await.headers()["etag"].clone();
    let b = app.get("/assets/api.js").await.headers()["etag"].clone();
    assert_ne!(a, b);
}

#[tokio::test]
async fn unknown_assets_are_the_404_envelope() {
    let app = spawn_app().await;
    for path in [
        "/assets/nope.js",
        "/assets/vendor/nope.js",
        "/assets/vendor/LICENSE.three",
        "/assets/..%2FCargo.toml",
        "/assets/vendor/..%2F..%2FCargo.toml",
        "/assets/index.html",
    ] {
        let message = assert_error(app.get(path).await, 404, "not_found").await;
        assert!(message.contains("no asset"), "{path}: {message}");
    }
    // Deeper paths match no route at all: the router's own 404, still the envelope.
    assert_error(app.get("/assets/vendor/x/y.js").await, 404, "not_found").await;
}

#[tokio::test]
async fn the_dashboard_needs_no_token_but_the_api_still_does() {
    let app = spawn_with(Config {
        token: Some(TOKEN.into()),
        ..Config::default()
    })
    .await;
    let seen = crawl(&app).await;
    assert!(seen.len() >= 9, "{seen:?}");
    // The page's `?token=` is for the page; the server serves it either way.
    let r = app.get(&format!("/?token={TOKEN}")).await;
    assert_eq!(r.status(), 200);
    // What the page then calls is still guarded.
    assert_error(app.get("/v1/presets").await, 401, "unauthorized").await;
    let r = app
        .client
        .get(app.url("/v1/presets"))
        .bearer_auth(TOKEN)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
}

#[test]
fn the_spec_lists_exactly_the_embedded_assets() {
    let spec = spec();
    for (path, table) in [
        ("/assets/{name}", ASSETS),
        ("/assets/vendor/{name}", VENDOR),
    ] {
        let in_spec: BTreeSet<&str> = spec["paths"][path]["get"]["parameters"][0]["schema"]["enum"]
            .as_array()
            .unwrap_or_else(|| panic!("{path}: no enum of names"))
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        let embedded: BTreeSet<&str> = table.iter().map(|a| a.name).collect();
        assert_eq!(in_spec, embedded, "{path}: spec (left) vs embedded (right)");
    }
}

#[tokio::test]
async fn head_answers_like_get_without_a_body() {
    let app = spawn_app().await;
    let r = app.client.head(app.url("/")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(content_type(&r), "text/html; charset=utf-8");
    assert!(r.bytes().await.unwrap().is_empty());
}

#[test]
fn the_printed_url_is_one_a_local_browser_can_open() {
    use auvswarm::server::dashboard_url;
    assert_eq!(
        dashboard_url("127.0.0.1:8080".parse().unwrap()),
        "http://127.0.0.1:8080/"
    );
    assert_eq!(
        dashboard_url("0.0.0.0:9000".parse().unwrap()),
        "http://127.0.0.1:9000/"
    );
    assert_eq!(
        dashboard_url("[::]:80".parse().unwrap()),
        "http://[::1]:80/"
    );
}

#[tokio::test]
async fn every_shipped_sweep_study_is_served_and_offered_by_the_sweeps_view() {
    let app = spawn_app().await;
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/api/sweeps");
    let view =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/sweeps.js")).unwrap();
    let mut studies = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        studies += 1;
        let name = path.file_name().unwrap().to_str().unwrap().to_owned();
        let r = app.get(&format!("/assets/{name}")).await;
        assert_eq!(r.status(), 200, "{name}");
        assert_eq!(content_type(&r), "application/json", "{name}");
        let body = r.bytes().await.unwrap();
        assert!(body == std::fs::read(&path).unwrap(), "{name} differs");
        let stem = name.trim_end_matches(".json");
        assert!(
            view.contains(&format!("'{stem}'")),
            "sweeps.js does not offer {stem}"
        );
    }
    assert!(studies >= 3, "{studies} studies");
}
