//! The bridge's input bounds (issue 24, items 12 and 19), on no network
//! namespace: a duration flag that is not a finite number of seconds up to
//! a day, and certificate files that cannot serve the link, are refused at
//! start with exit 2 naming the flag or the file.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::*;

/// `tauguard-bridge ARGS`, which must end within `limit`.
fn bridge(args: &[&str], limit: Duration) -> Output {
    let start = Instant::now();
    let mut child = Command::new(bridge_bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start tauguard-bridge");
    while child.try_wait().expect("try_wait").is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("tauguard-bridge {args:?} still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("its output")
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Item 12: `probe --seconds nan` panicked in `Duration::from_secs_f64`,
/// and `--seconds inf` was clamped to 600 in silence.
#[test]
fn probe_seconds_that_are_not_a_finite_number_up_to_a_day_are_refused() {
    for s in ["nan", "inf", "-1", "0", "1e7"] {
        let out = bridge(
            &[
                "probe",
                "--run-id",
                "bounds-probe",
                "--insecure",
                "--connect",
                "tcp/127.0.0.1:9",
                &format!("--seconds={s}"),
            ],
            Duration::from_secs(30),
        );
        let t = text(&out);
        assert_eq!(out.status.code(), Some(2), "--seconds {s}:\n{t}");
        assert!(t.contains("--seconds"), "--seconds {s} not named:\n{t}");
        assert!(!t.contains("panicked"), "--seconds {s}:\n{t}");
    }
}

/// A CA and two host certificates (`plant`, `controller`) in `dir`.
fn certificates(dir: &Path) {
    make_ca(dir, "run");
    make_host_cert(dir, "plant", "plant", "127.0.0.1", "run", "run");
    make_host_cert(dir, "controller", "controller", "127.0.0.1", "run", "run");
}

/// `tauguard-bridge run` on the configuration `config`: it must refuse at
/// start (well inside its 60 s connect timeout), exit 2, naming `names`.
fn refused_at_start(config: &Path, names: &[&str]) {
    let start = Instant::now();
    let out = bridge(
        &[
            "run",
            "--side",
            "plant",
            "--run-id",
            "bounds-tls",
            "--config",
            config.to_str().unwrap(),
            "--listen",
            "quic/127.0.0.1:0",
        ],
        Duration::from_secs(30),
    );
    let t = text(&out);
    assert_eq!(out.status.code(), Some(2), "{}:\n{t}", config.display());
    for n in names {
        assert!(t.contains(n), "{n:?} not named:\n{t}");
    }
    assert!(start.elapsed() < Duration::from_secs(20), "{t}");
}

/// Item 19: a garbage certificate, or a certificate paired with another
/// host's key, made both bridges wait out the connect timeout and exit 10
/// (link lost). They are read and checked at start: exit 2, the file named.
#[test]
fn bad_certificate_files_are_refused_at_start_naming_the_file() {
    let dir = fresh_dir("bounds-tls");
    certificates(&dir);
    // The good configuration passes the check.
    let good = tauguard_bridge::config::load(
        &tauguard_bridge::config::Overrides {
            file: Some(dir.join("plant.toml")),
            listen: vec!["quic/127.0.0.1:0".into()],
            ..Default::default()
        },
        10_000,
    );
    assert!(good.is_ok(), "{good:?}");

    // A garbage certificate.
    std::fs::write(dir.join("garbage.pem"), "this is not a certificate\n").unwrap();
    let cfg = dir.join("garbage.toml");
    std::fs::write(
        &cfg,
        "[tls]\nca = \"run-ca.pem\"\ncertificate = \"garbage.pem\"\nprivate_key = \"plant.key\"\n",
    )
    .unwrap();
    refused_at_start(
        &cfg,
        &["tls.certificate", "garbage.pem", "no PEM certificate"],
    );

    // A PEM block whose bytes are not X.509.
    std::fs::write(
        dir.join("bad-der.pem"),
        "-----BEGIN CERTIFICATE-----\nAAECAwQFBgcICQ==\n-----END CERTIFICATE-----\n",
    )
    .unwrap();
    let cfg = dir.join("bad-der.toml");
    std::fs::write(
        &cfg,
        "[tls]\nca = \"run-ca.pem\"\ncertificate = \"bad-der.pem\"\nprivate_key = \"plant.key\"\n",
    )
    .unwrap();
    refused_at_start(&cfg, &["tls.certificate", "bad-der.pem", "X.509"]);

    // The plant's certificate with the controller's key.
    let cfg = dir.join("mismatch.toml");
    std::fs::write(
        &cfg,
        "[tls]\nca = \"run-ca.pem\"\ncertificate = \"plant.pem\"\nprivate_key = \"controller.key\"\n",
    )
    .unwrap();
    refused_at_start(&cfg, &["tls.private_key", "controller.key", "plant.pem"]);

    // A garbage CA.
    let cfg = dir.join("bad-ca.toml");
    std::fs::write(
        &cfg,
        "[tls]\nca = \"garbage.pem\"\ncertificate = \"plant.pem\"\nprivate_key = \"plant.key\"\n",
    )
    .unwrap();
    refused_at_start(&cfg, &["tls.ca", "garbage.pem"]);

    // A key file that holds no key.
    let cfg = dir.join("bad-key.toml");
    std::fs::write(
        &cfg,
        "[tls]\nca = \"run-ca.pem\"\ncertificate = \"plant.pem\"\nprivate_key = \"garbage.pem\"\n",
    )
    .unwrap();
    refused_at_start(&cfg, &["tls.private_key", "garbage.pem"]);
}
