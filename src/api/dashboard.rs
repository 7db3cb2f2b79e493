//! The built-in dashboard: the page at `/` and its static assets at `/assets/{name}` and
//! `/assets/vendor/{name}`, embedded in the binary so a release build serves it with no
//! build step and no files beside it. The page reaches the API like any other client.

use std::sync::LazyLock;

use axum::extract::Path;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use super::error::{ApiError, ErrorCode};

/// One embedded file.
#[derive(Debug)]
pub struct Asset {
    /// Its name in the URL, after `/assets/` or `/assets/vendor/`.
    pub name: &'static str,
    /// The `Content-Type` it is served with.
    pub content_type: &'static str,
    /// The file itself.
    pub bytes: &'static [u8],
}

const HTML: &str = "text/html; charset=utf-8";
const JS: &str = "text/javascript; charset=utf-8";
const CSS: &str = "text/css; charset=utf-8";
const JSON: &str = "application/json";

macro_rules! embed {
    ($dir:literal, $name:literal, $type:expr) => {
        Asset {
            name: $name,
            content_type: $type,
            bytes: include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/", $dir, "/", $name)),
        }
    };
}

/// The page served at `/`.
pub static INDEX: Asset = embed!("assets", "index.html", HTML);

/// The dashboard's own modules and styles, and the sweep studies of `api/sweeps/`, served at
/// `/assets/{name}`.
pub static ASSETS: &[Asset] = &[
    embed!("assets", "app.js", JS),
    embed!("assets", "api.js", JS),
    embed!("assets", "view3d.js", JS),
    embed!("assets", "plots.js", JS),
    embed!("assets", "style.css", CSS),
    embed!("assets", "sweeps.js", JS),
    // The shipped studies, for the Sweeps view's "start one of them".
    embed!("api/sweeps", "small.json", JSON),
    embed!("api/sweeps", "paper-seeds.json", JSON),
    embed!("api/sweeps", "integration.json", JSON),
    embed!("api/sweeps", "stress.json", JSON),
];

/// The vendored libraries (see `assets/vendor/README.md`), served at `/assets/vendor/{name}`.
pub static VENDOR: &[Asset] = &[
    embed!("assets/vendor", "three.module.min.js", JS),
    embed!("assets/vendor", "OrbitControls.js", JS),
    embed!("assets/vendor", "uPlot.iife.min.js", JS),
    embed!("assets/vendor", "uPlot.min.css", CSS),
];

/// Names are not content-hashed, so a long max-age would keep a stale page after an
/// upgrade; `no-cache` lets browsers keep the bytes but revalidate them (a cheap 304 on
/// the ETag).
const CACHE_CONTROL: &str = "no-cache";

/// ETags, computed once per process: the assets cannot change while it runs.
static ETAGS: LazyLock<Vec<(&'static Asset, String)>> = LazyLock::new(|| {
    std::iter::once(&INDEX)
        .chain(ASSETS)
        .chain(VENDOR)
        .map(|a| (a, etag_of(a.bytes)))
        .collect()
});

/// A strong ETag from FNV-1a over the bytes (stable across builds of the same file,
/// unlike `DefaultHasher`).
fn etag_of(bytes: &[u8]) -> String {
    let hash = bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    format!("\"{hash:016x}-{:x}\"", bytes.len())
}

fn etag(asset: &'static Asset) -> &'static str {
    ETAGS
        .iter()
        .find(|(a, _)| std::ptr::eq(*a, asset))
        .map(|(_, e)| e.as_str())
        .expect("every embedded asset has an etag")
}

/// `If-None-Match` holds the current tag (or `*`): the client's copy is still good.
fn not_modified(headers: &HeaderMap, etag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
        .any(|tag| tag == "*" || tag == etag || tag.strip_prefix("W/") == Some(etag))
}

fn serve(asset: &'static Asset, headers: &HeaderMap) -> Response {
    let etag = etag(asset);
    let common = [
        (
            header::CACHE_CONTROL,
            HeaderValue::from_static(CACHE_CONTROL),
        ),
        (header::ETAG, HeaderValue::from_static(etag)),
        (
            header::X_CONTENT_TYPE_OPTIONS,
            HeaderValue::from_static("nosniff"),
        ),
    ];
    if not_modified(headers, etag) {
        return (StatusCode::NOT_MODIFIED, common).into_response();
    }
    (
        common,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static(asset.content_type),
        )],
        asset.bytes,
    )
        .into_response()
}

fn lookup(table: &'static [Asset], name: &str, prefix: &str) -> Result<&'static Asset, ApiError> {
    table
        .iter()
        .find(|a| a.name == name)
        .ok_or_else(|| ApiError::new(ErrorCode::NotFound, format!("no asset {prefix}{name}")))
}

/// `GET /`: the dashboard page.
pub async fn index(headers: HeaderMap) -> Response {
    serve(&INDEX, &headers)
}

/// `GET /assets/{name}`: one of the dashboard's own files; 404 `not_found` otherwise.
pub async fn asset(Path(name): Path<String>, headers: HeaderMap) -> Result<Response, ApiError> {
    Ok(serve(lookup(ASSETS, &name, "/assets/")?, &headers))
}

/// `GET /assets/vendor/{name}`: one of the vendored libraries; 404 `not_found` otherwise.
pub async fn vendor_asset(
    Path(name): Path<String>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    Ok(serve(lookup(VENDOR, &name, "/assets/vendor/")?, &headers))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn etags_differ_between_assets_and_are_quoted() {
        let tags: Vec<&str> = std::iter::once(&INDEX)
            .chain(ASSETS)
            .chain(VENDOR)
            .map(etag)
            .collect();
        for (i, a) in tags.iter().enumerate() {
            assert!(a.starts_with('"') && a.ends_with('"'), "{a}");
            assert!(!tags[i + 1..].contains(a), "duplicate etag {a}");
        }
    }

    #[test]
    fn if_none_match_accepts_lists_weak_tags_and_star() {
        let tag = "\"abc-1\"";
        let headers = |v: &'static str| {
            let mut h = HeaderMap::new();
            h.insert(header::IF_NONE_MATCH, HeaderValue::from_static(v));
            h
        };
        assert!(not_modified(&headers("\"x\", \"abc-1\""), tag));
        assert!(not_modified(&headers("W/\"abc-1\""), tag));
        assert!(not_modified(&headers("*"), tag));
        assert!(!not_modified(&headers("\"abc-2\""), tag));
        assert!(!not_modified(&HeaderMap::new(), tag));
    }
}
