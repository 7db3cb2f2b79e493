//! The contract between `openapi.yaml`, the router and the example files: the spec's
//! operations are exactly the router's routes, public exactly where the router needs no
//! token, its error codes are exactly `ErrorCode::ALL`, and every example validates.

use std::collections::BTreeSet;

use auvswarm::api::{Access, ErrorCode, route_specs};
use serde_json::{Value, json};

pub fn spec() -> Value {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap();
    serde_yaml_ng::from_str(&text).expect("openapi.yaml is YAML")
}

const METHODS: [&str; 8] = [
    "get", "put", "post", "delete", "options", "head", "patch", "trace",
];

fn operations(spec: &Value) -> impl Iterator<Item = (String, String, &Value)> {
    spec["paths"]
        .as_object()
        .unwrap()
        .iter()
        .flat_map(|(path, item)| {
            item.as_object()
                .unwrap()
                .iter()
                .filter(|(k, _)| METHODS.contains(&k.as_str()))
                .map(move |(method, op)| (method.to_uppercase(), path.clone(), op))
        })
}

#[test]
fn spec_is_openapi_3_1() {
    let spec = spec();
    assert_eq!(spec["openapi"], "3.1.0");
}

#[test]
fn spec_operations_are_the_router_routes() {
    let spec = spec();
    let in_spec: BTreeSet<(String, String)> = operations(&spec).map(|(m, p, _)| (m, p)).collect();
    let in_router: BTreeSet<(String, String)> = route_specs()
        .into_iter()
        .map(|r| (r.method.to_string(), r.path.to_owned()))
        .collect();
    assert_eq!(in_spec, in_router, "spec (left) vs router (right)");
}

#[test]
fn spec_security_matches_route_access() {
    let spec = spec();
    for route in route_specs() {
        let op = &spec["paths"][route.path][route.method.as_str().to_lowercase()];
        let public_in_spec = op.get("security") == Some(&json!([]));
        assert_eq!(
            public_in_spec,
            route.access == Access::Public,
            "{} {}: spec security vs router access {:?}",
            route.method,
            route.path,
            route.access
        );
    }
}

#[test]
fn every_operation_documents_its_errors_and_an_operation_id() {
    let spec = spec();
    let mut ids = BTreeSet::new();
    for (method, path, op) in operations(&spec) {
        assert!(
            op["responses"].get("default").is_some(),
            "{method} {path}: no default (error) response"
        );
        let id = op["operationId"]
            .as_str()
            .unwrap_or_else(|| panic!("{method} {path}: no operationId"));
        assert!(ids.insert(id.to_owned()), "duplicate operationId {id}");
    }
}

#[test]
fn spec_error_codes_are_the_servers() {
    let spec = spec();
    let in_spec: Vec<&str> = spec["components"]["schemas"]["ErrorCode"]["enum"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let in_code: Vec<&str> = ErrorCode::ALL.iter().map(|c| c.as_str()).collect();
    assert_eq!(in_spec, in_code);
}

/// A validator for the schema at `pointer` (`#/components/schemas/X`), resolving `$ref`s
/// inside the whole spec: the spec itself is the root resource, with a `$ref` added at the
/// top (2020-12 allows `$ref` beside other keywords, and unknown keywords such as `paths`
/// are ignored).
pub fn validator(spec: &Value, pointer: &str) -> jsonschema::Validator {
    let mut root = spec.clone();
    let obj = root.as_object_mut().unwrap();
    obj.insert(
        "$schema".into(),
        json!("https://json-schema.org/draft/2020-12/schema"),
    );
    obj.insert("$ref".into(), json!(pointer));
    jsonschema::validator_for(&root).unwrap_or_else(|e| panic!("{pointer}: {e}"))
}

pub fn assert_valid(v: &jsonschema::Validator, instance: &Value, what: &str) {
    let errors: Vec<String> = v
        .iter_errors(instance)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(errors.is_empty(), "{what}: {errors:#?}");
}

#[test]
fn the_validator_rejects_what_the_server_rejects() {
    // Guard against a vacuous validator: unknown fields and wrong shapes must fail.
    let spec = spec();
    let v = validator(&spec, "#/components/schemas/HungarianRequest");
    assert!(v.is_valid(&json!({"cost": [[1, null]], "maximize": true})));
    assert!(!v.is_valid(&json!({"cost": [[1]], "maximise": true})));
    assert!(!v.is_valid(&json!({"cost": [["x"]]})));
    assert!(!v.is_valid(&json!({})));
    let v = validator(&spec, "#/components/schemas/PrimRequest");
    assert!(!v.is_valid(&json!({"positions": [[0, 0]]})));
    // Sessions: exactly one source, no seed beside a replay, no unknown fields.
    let v = validator(&spec, "#/components/schemas/CreateSessionRequest");
    assert!(v.is_valid(&json!({"preset": "paper", "mode": {"kind": "fast"}})));
    assert!(!v.is_valid(&json!({})));
    assert!(!v.is_valid(&json!({"preset": "paper", "colour": 1})));
    assert!(
        !v.is_valid(&json!({"preset": "paper", "scenario": {"duration_s": 1, "followers": []}}))
    );
    assert!(!v.is_valid(&json!({"preset": "paper", "mode": {"kind": "fast", "speed": 2}})));
    let v = validator(&spec, "#/components/schemas/ControlRequest");
    assert!(v.is_valid(&json!({"action": "step"})));
    assert!(!v.is_valid(&json!({"action": "start", "steps": 2})));
    assert!(!v.is_valid(&json!({"action": "run_until"})));
    let v = validator(&spec, "#/components/schemas/InjectRequest");
    assert!(v.is_valid(&json!({"kind": "comm_loss", "vehicle": 2})));
    assert!(!v.is_valid(&json!({"kind": "comm_loss", "vehicle": 2, "x": 1})));
    assert!(
        !v.is_valid(&json!({"kind": "actuator_fault", "vehicle": 2, "health": [0, 1, 1, 1, 1, 1]}))
    );
    let v = validator(&spec, "#/components/schemas/ScheduledEvent");
    assert!(!v.is_valid(&json!({"kind": "comm_loss", "vehicle": 2})));
}

/// Asserts `body` validates against the spec's schema `name` (responses in other tests).
pub fn assert_matches_schema(name: &str, body: &Value) {
    let spec = spec();
    let v = validator(&spec, &format!("#/components/schemas/{name}"));
    assert_valid(&v, body, name);
}

#[test]
fn every_example_file_validates_against_its_schema() {
    let spec = spec();
    let patterns: Vec<(String, String)> = spec["x-example-files"]
        .as_object()
        .expect("x-example-files maps file patterns to schemas")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_str().unwrap().to_owned()))
        .collect();
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/api/examples");
    let mut checked = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if !name.ends_with(".json") {
            continue;
        }
        let matching: Vec<&(String, String)> = patterns
            .iter()
            .filter(|(p, _)| glob_match(p, &name))
            .collect();
        assert_eq!(
            matching.len(),
            1,
            "{name} must match exactly one x-example-files pattern"
        );
        let text = std::fs::read_to_string(format!("{dir}/{name}")).unwrap();
        let instance: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_valid(&validator(&spec, &matching[0].1), &instance, &name);
        checked += 1;
    }
    assert!(checked > 0, "no example files in {dir}");
}

#[test]
fn inline_request_examples_validate_against_their_operation_schema() {
    let spec = spec();
    for (method, path, op) in operations(&spec) {
        let Some(media) = op.pointer("/requestBody/content/application~1json") else {
            continue;
        };
        let pointer = media["schema"]["$ref"]
            .as_str()
            .expect("request schemas are $refs");
        let v = validator(&spec, pointer);
        for (name, example) in media["examples"].as_object().into_iter().flatten() {
            assert_valid(
                &v,
                &example["value"],
                &format!("{method} {path} example {name}"),
            );
        }
    }
}

/// `*` matches any run of characters; nothing else is special.
fn glob_match(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == name,
        Some((prefix, rest)) => {
            let Some(tail) = name.strip_prefix(prefix) else {
                return false;
            };
            (0..=tail.len()).any(|i| tail.is_char_boundary(i) && glob_match(rest, &tail[i..]))
        }
    }
}

#[test]
fn glob() {
    assert!(glob_match("prim-*.json", "prim-paper.json"));
    assert!(!glob_match("prim-*.json", "hungarian-paper.json"));
    assert!(glob_match("*", ""));
}

#[test]
fn the_scenario_files_validate_against_the_scenario_schema() {
    // The schema must accept every scenario the server accepts, or schema-driven clients
    // (and fuzzers) would be told real scenarios are invalid.
    let spec = spec();
    let v = validator(&spec, "#/components/schemas/Scenario");
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/api/scenarios");
    // Every shipped example, so a new one cannot be left out.
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".json"))
        .collect();
    names.sort();
    assert!(names.len() >= 4, "{names:?}");
    for name in &names {
        let text = std::fs::read_to_string(format!("{dir}/{name}")).unwrap();
        let instance: Value = serde_json::from_str(&text).unwrap();
        assert_valid(&v, &instance, name);
    }
    for name in auvswarm::core::scenario::PRESETS {
        let s = auvswarm::core::scenario::preset(name).unwrap();
        assert_valid(&v, &serde_json::to_value(&s).unwrap(), name);
    }
}
