//! What large downloads cost the server: a server on a loopback port in this process, one
//! session of a generated 200-follower swarm run to `DOWNLOAD_T` seconds (fast), then four
//! clients downloading its whole telemetry at once (JSON, then CSV, then its MCAP
//! recording) while another polls `/healthz` every 10 ms:
//!
//!     cargo run --release --example download_memory
//!
//! Prints the body sizes and download times, the process's resident memory (VmRSS) before
//! the downloads and its peak while they ran (sampled every 2 ms, and VmHWM), and the
//! `/healthz` latency percentiles meanwhile. The clients only count the bytes they read, so
//! the memory is the server's. `DOWNLOAD_T` (default 7.7 s: 154 000 rows, about 300 MB of
//! JSON) and `DOWNLOAD_CLIENTS` (default 4) change the load.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use auvswarm::config::Config;
use serde_json::{Value, json};
use tokio::net::TcpListener;

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A field of /proc/self/status, in MB.
fn status_mb(field: &str) -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix(field))
        .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("a kB field");
    kb / 1024.0
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

async fn download(client: reqwest::Client, url: String) -> (u64, f64) {
    let start = Instant::now();
    let mut r = client.get(url).send().await.expect("GET telemetry");
    assert_eq!(r.status(), 200);
    let mut bytes = 0u64;
    while let Some(chunk) = r.chunk().await.expect("download") {
        bytes += chunk.len() as u64;
    }
    (bytes, start.elapsed().as_secs_f64())
}

fn main() {
    let run_to = env_f64("DOWNLOAD_T", 7.7);
    let clients = env_f64("DOWNLOAD_CLIENTS", 4.0) as usize;
    // The server on a runtime of its own, two workers as on the development machine.
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("server runtime");
        rt.block_on(async move {
            let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
            addr_tx.send(listener.local_addr().unwrap()).unwrap();
            auvswarm::server::run(listener, Config::default(), std::future::pending())
                .await
                .expect("server");
        });
    });
    let addr = addr_rx.recv().expect("server address");
    let url = move |path: &str| format!("http://{addr}{path}");
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("client runtime");
    rt.block_on(async move {
        let client = reqwest::Client::new();
        let r = client
            .post(url("/v1/sessions"))
            .json(&json!({"preset": "swarm", "followers": 200, "mode": "fast", "autostart": false}))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 201);
        let id = r.json::<Value>().await.unwrap()["session"]["id"]
            .as_str()
            .unwrap()
            .to_owned();
        let start = Instant::now();
        let r = client
            .post(url(&format!("/v1/sessions/{id}/control")))
            .json(&json!({"action": "run_until", "t": run_to}))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "{}", r.text().await.unwrap());
        loop {
            let info: Value = client
                .get(url(&format!("/v1/sessions/{id}")))
                .send()
                .await
                .unwrap()
                .json()
                .await
                .unwrap();
            if info["session"]["state"] == "paused" {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        println!(
            "session: 200 followers run to t = {run_to} s in {:.1} s",
            start.elapsed().as_secs_f64()
        );

        for format in ["json", "csv", "mcap"] {
            tokio::time::sleep(Duration::from_millis(500)).await;
            let before = status_mb("VmRSS:");
            let hwm_before = status_mb("VmHWM:");
            let done = Arc::new(AtomicBool::new(false));
            let peak_kb = Arc::new(AtomicU64::new(0));
            let sampler = {
                let done = done.clone();
                let peak_kb = peak_kb.clone();
                std::thread::spawn(move || {
                    while !done.load(Ordering::Acquire) {
                        let kb = (status_mb("VmRSS:") * 1024.0) as u64;
                        peak_kb.fetch_max(kb, Ordering::AcqRel);
                        std::thread::sleep(Duration::from_millis(2));
                    }
                })
            };
            let health = {
                let client = client.clone();
                let done = done.clone();
                let url = url("/healthz");
                tokio::spawn(async move {
                    let mut ms = Vec::new();
                    while !done.load(Ordering::Acquire) {
                        let t = Instant::now();
                        let r = client.get(&url).send().await.expect("healthz");
                        assert_eq!(r.status(), 200);
                        r.bytes().await.unwrap();
                        ms.push(t.elapsed().as_secs_f64() * 1000.0);
                        tokio::time::sleep(Duration::from_millis(10)).await;
                    }
                    ms
                })
            };
            let start = Instant::now();
            let downloads: Vec<_> = (0..clients)
                .map(|_| {
                    tokio::spawn(download(
                        client.clone(),
                        url(&if format == "mcap" {
                            format!("/v1/sessions/{id}/recording.mcap")
                        } else {
                            format!("/v1/sessions/{id}/telemetry?format={format}")
                        }),
                    ))
                })
                .collect();
            let mut sizes = Vec::new();
            for d in downloads {
                sizes.push(d.await.unwrap());
            }
            let wall = start.elapsed().as_secs_f64();
            done.store(true, Ordering::Release);
            sampler.join().unwrap();
            let mut ms = health.await.unwrap();
            ms.sort_by(f64::total_cmp);
            let peak = peak_kb.load(Ordering::Acquire) as f64 / 1024.0;
            println!(
                "{format}: {clients} downloads of {:.1} MB each at once in {wall:.2} s (each {})",
                sizes[0].0 as f64 / 1e6,
                sizes
                    .iter()
                    .map(|(_, s)| format!("{s:.2} s"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            assert!(sizes.iter().all(|(b, _)| *b == sizes[0].0), "every client got the same body");
            println!(
                "  RSS before {before:.1} MB, peak {peak:.1} MB (+{:.1} MB); VmHWM {hwm_before:.1} -> {:.1} MB",
                peak - before,
                status_mb("VmHWM:")
            );
            println!(
                "  /healthz over {} requests: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
                ms.len(),
                percentile(&ms, 0.5),
                percentile(&ms, 0.99),
                ms[ms.len() - 1]
            );
        }
    });
}
