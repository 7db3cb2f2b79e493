//! `ApiJson<T>`: axum's `Json` with our error envelope, and `ApiQuery<T>` for query
//! strings. A malformed body, a wrong shape,
//! an unknown field, a missing content type or an oversized body all become an
//! [`ApiError`] whose message says where (`cost[2][1]: invalid type ...`).

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Path, Request};
use axum::http::request::Parts;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde::de::DeserializeOwned;
use uuid::Uuid;

use super::error::{ApiError, ErrorCode};
use crate::core::de::{reword, split_path};

/// A JSON request body (deserialized with path-aware errors) or a JSON response.
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiJson<T>(pub T);

impl<T, S> FromRequest<S> for ApiJson<T>
where
    T: DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        if !is_json(req.headers()) {
            return Err(ApiError::new(
                ErrorCode::UnsupportedMediaType,
                "expected a body with content-type: application/json",
            ));
        }
        let limit = req.extensions().get::<BodyLimitBytes>().map(|l| l.0);
        let bytes = Bytes::from_request(req, state).await.map_err(|rejection| {
            // The only rejection with its own status worth keeping is the length limit.
            if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::new(ErrorCode::PayloadTooLarge, too_large(limit))
            } else {
                ApiError::new(
                    ErrorCode::BadRequest,
                    format!("could not read the body: {rejection}"),
                )
            }
        })?;
        parse(&bytes).map(ApiJson)
    }
}

/// A query string deserialized with our envelope: 400 `bad_request` naming the parameter.
#[derive(Debug, Clone)]
pub struct ApiQuery<T>(pub T);

impl<T, S> FromRequestParts<S> for ApiQuery<T>
where
    T: DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        parse_query(parts.uri.query().unwrap_or("")).map(ApiQuery)
    }
}

/// Deserializes a query string as `T`; the error names the parameter.
pub fn parse_query<T: DeserializeOwned>(query: &str) -> Result<T, ApiError> {
    let de = serde_urlencoded::Deserializer::new(form_urlencoded::parse(query.as_bytes()));
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let text = reword(&e.into_inner().to_string());
        let message = if path == "." {
            format!("invalid query string: {text}")
        } else {
            let expected = match text.as_str() {
                "invalid float literal" => " (expected a number)",
                "invalid digit found in string" => " (expected a non-negative integer)",
                _ => "",
            };
            format!("invalid query string: parameter `{path}`: {text}{expected}")
        };
        ApiError::new(ErrorCode::BadRequest, message)
    })
}

impl<T: Serialize> IntoResponse for ApiJson<T> {
    fn into_response(self) -> Response {
        axum::Json(self.0).into_response()
    }
}

/// `application/json`, or any `application/*+json`, with or without parameters.
fn is_json(headers: &HeaderMap) -> bool {
    let Some(value) = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
    else {
        return false;
    };
    let essence = value
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
}

/// Deserializes `bytes` as `T`, naming the path of the first bad value. Every request
/// body is a JSON object: serde would otherwise take an array for a struct (its fields in
/// order), which the spec does not allow. (Other scalars reach `T`, whose own message says
/// what form it takes.)
pub fn parse<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'[')
        && serde_json::from_slice::<serde::de::IgnoredAny>(bytes).is_ok()
    {
        return Err(ApiError::new(
            ErrorCode::InvalidInput,
            "invalid request body: expected a JSON object, got an array",
        ));
    }
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        json_error(&path, &inner)
    })?;
    // Trailing garbage after the value is a syntax error, as in `serde_json::from_slice`.
    de.end().map_err(|e| json_error(".", &e))?;
    Ok(value)
}

fn json_error(path: &str, e: &serde_json::Error) -> ApiError {
    use serde_json::error::Category;
    let code = match e.classify() {
        Category::Data => ErrorCode::InvalidInput,
        Category::Syntax | Category::Eof | Category::Io => ErrorCode::MalformedJson,
    };
    let what = match code {
        ErrorCode::InvalidInput => "invalid request body",
        _ => "malformed JSON",
    };
    let mut text = reword(&e.to_string());
    if code == ErrorCode::InvalidInput {
        // The position says nothing the path does not, for a value of the wrong shape.
        if let Some(i) = text.rfind(" at line ") {
            text.truncate(i);
        }
    }
    // A value decoded by hand names its own inner path first (`health: ...`).
    let message = match (path, split_path(&text)) {
        (".", None) => format!("{what}: {text}"),
        (".", Some((inner, rest))) => format!("{what} at {inner}: {rest}"),
        (outer, Some((inner, rest))) => format!("{what} at {outer}.{inner}: {rest}"),
        (outer, None) => format!("{what} at {outer}: {text}"),
    };
    ApiError::new(code, message)
}

/// What `DefaultBodyLimit`-style limits the route has: set per route by the router so a
/// refusal can state the limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BodyLimitBytes(pub usize);

/// The message of a body over `limit` bytes.
pub fn too_large(limit: Option<usize>) -> String {
    match limit {
        Some(n) => format!("request body is larger than the limit of {n} bytes"),
        None => "request body is larger than the limit".to_owned(),
    }
}

/// The route's `{id}` segment as a UUID: one that is not names no `kind` (`not_found`, with
/// the segment echoed to 64 characters: it is client text of any length).
pub async fn path_uuid<S: Send + Sync>(
    parts: &mut Parts,
    state: &S,
    kind: &str,
    not_found: ErrorCode,
) -> Result<Uuid, ApiError> {
    let Path(raw) = Path::<String>::from_request_parts(parts, state)
        .await
        .map_err(|e| ApiError::new(ErrorCode::BadRequest, e.body_text()))?;
    parse_uuid(&raw, kind, not_found)
}

/// A path segment as the id of a `kind`; anything but a UUID names none (`not_found`).
pub fn parse_uuid(raw: &str, kind: &str, not_found: ErrorCode) -> Result<Uuid, ApiError> {
    Uuid::parse_str(raw).map_err(|_| {
        let shown: String = raw.chars().take(64).collect();
        ApiError::new(
            not_found,
            format!("no {kind} {shown:?}: {kind} ids are UUIDs"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)] // fields are read only through Debug in failure output
    struct Req {
        cost: Vec<Vec<Option<f64>>>,
        #[serde(default)]
        maximize: bool,
    }

    fn err(body: &str) -> ApiError {
        parse::<Req>(body.as_bytes()).unwrap_err()
    }

    #[test]
    fn syntax_errors_are_400_with_position() {
        let e = err(r#"{"cost": [[1, 2]"#);
        assert_eq!(e.code(), ErrorCode::MalformedJson);
        assert!(e.message().contains("line 1"), "{}", e.message());
        assert_eq!(err("").code(), ErrorCode::MalformedJson);
        assert_eq!(err(r#"{"cost": []} x"#).code(), ErrorCode::MalformedJson);
    }

    #[test]
    fn out_of_range_number_is_rejected_with_its_path() {
        // 1e999 is valid JSON grammar but not an f64; NaN cannot be written in JSON at all.
        let e = err(r#"{"cost": [[1, 1e999]]}"#);
        assert_eq!(e.code(), ErrorCode::MalformedJson);
        assert!(e.message().contains("cost[0][1]"), "{}", e.message());
        assert!(
            e.message().contains("number out of range"),
            "{}",
            e.message()
        );
    }

    #[test]
    fn shape_errors_are_422_with_path() {
        let e = err(r#"{"cost": [[1, "x"]]}"#);
        assert_eq!(e.code(), ErrorCode::InvalidInput);
        assert!(e.message().contains("cost[0][1]"), "{}", e.message());
        let e = err(r#"{"cost": [[1]], "maximise": true}"#);
        assert_eq!(e.code(), ErrorCode::InvalidInput);
        assert!(
            e.message().contains("unknown field `maximise`"),
            "{}",
            e.message()
        );
        let e = err(r#"{"maximize": true}"#);
        assert!(
            e.message().contains("missing field `cost`"),
            "{}",
            e.message()
        );
        let e = err(r#"[1, 2]"#);
        assert_eq!(e.code(), ErrorCode::InvalidInput);
    }

    #[test]
    fn content_types() {
        let mut h = HeaderMap::new();
        assert!(!is_json(&h));
        h.insert(
            header::CONTENT_TYPE,
            "application/json; charset=utf-8".parse().unwrap(),
        );
        assert!(is_json(&h));
        h.insert(header::CONTENT_TYPE, "Application/JSON".parse().unwrap());
        assert!(is_json(&h));
        h.insert(
            header::CONTENT_TYPE,
            "application/problem+json".parse().unwrap(),
        );
        assert!(is_json(&h));
        h.insert(header::CONTENT_TYPE, "text/plain".parse().unwrap());
        assert!(!is_json(&h));
    }
}
