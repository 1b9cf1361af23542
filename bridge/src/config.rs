//! The bridge's configuration: the endpoints it listens on and connects
//! to, the certificates of its mutual-TLS link (named in a TOML file), and
//! the Zenoh configuration made of them (peer mode, no scouting of any
//! kind, explicit endpoints only).
//!
//! Every rejected value gets an error naming the field, the value and the
//! rule.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::json;

/// A configuration error: the field, the value, the rule.
#[derive(Debug, thiserror::Error)]
#[error("{field} = {value}: {rule}")]
pub struct ConfigError {
    /// The field (file key or command-line flag).
    pub field: String,
    /// The value given.
    pub value: String,
    /// What it must be.
    pub rule: String,
}

fn err(field: &str, value: impl std::fmt::Display, rule: impl Into<String>) -> ConfigError {
    ConfigError {
        field: field.to_string(),
        value: value.to_string(),
        rule: rule.into(),
    }
}

/// The configuration file, as written (paths relative to its folder).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileConfig {
    /// Endpoints to listen on, `quic/ADDRESS:PORT`.
    #[serde(default)]
    pub listen: Vec<String>,
    /// Endpoints to connect to, `quic/HOST:PORT`.
    #[serde(default)]
    pub connect: Vec<String>,
    /// The certificates.
    pub tls: Option<TlsFile>,
}

/// `[tls]` of the configuration file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsFile {
    /// The certificate authority that signed both hosts' certificates (PEM).
    pub ca: PathBuf,
    /// This host's certificate (PEM), signed by `ca`.
    pub certificate: PathBuf,
    /// This host's private key (PEM); keep it 0600.
    pub private_key: PathBuf,
    /// Whether the certificate of the host connected to must name the
    /// address or host name in the endpoint (default true).
    #[serde(default = "yes")]
    pub verify_name: bool,
    /// The common name (CN) the other host's certificate must carry: with
    /// it, Zenoh's access control lets only that peer publish or subscribe
    /// on this run's keys (default: any certificate signed by `ca`).
    pub peer_name: Option<String>,
}

fn yes() -> bool {
    true
}

/// Resolved TLS settings (absolute paths, checked readable).
#[derive(Debug, Clone)]
pub struct Tls {
    /// CA certificate.
    pub ca: PathBuf,
    /// This host's certificate.
    pub certificate: PathBuf,
    /// This host's private key.
    pub private_key: PathBuf,
    /// See [`TlsFile::verify_name`].
    pub verify_name: bool,
    /// See [`TlsFile::peer_name`].
    pub peer_name: Option<String>,
}

/// The link's settings, ready for Zenoh.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// Listen endpoints.
    pub listen: Vec<String>,
    /// Connect endpoints.
    pub connect: Vec<String>,
    /// `None` only with `--insecure`.
    pub tls: Option<Tls>,
    /// Zenoh's link lease, ms: a link silent this long is closed by Zenoh
    /// (the bridge's own `--link-timeout` usually ends the run first).
    pub lease_ms: u64,
}

/// What the command line adds to the file.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--config FILE`.
    pub file: Option<PathBuf>,
    /// `--listen` (replaces the file's `listen` when given).
    pub listen: Vec<String>,
    /// `--connect` (replaces the file's `connect` when given).
    pub connect: Vec<String>,
    /// `--insecure`.
    pub insecure: bool,
}

/// Read the configuration file (if any) and the command line into a
/// checked [`LinkConfig`].
pub fn load(o: &Overrides, lease_ms: u64) -> Result<LinkConfig, ConfigError> {
    let (file, dir) = match &o.file {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| err("--config", p.display(), format!("cannot be read: {e}")))?;
            let f: FileConfig = toml::from_str(&text).map_err(|e| {
                err(
                    "--config",
                    p.display(),
                    format!("is not a valid bridge configuration: {e}"),
                )
            })?;
            let dir = p
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."));
            (f, dir)
        }
        None => (FileConfig::default(), PathBuf::from(".")),
    };
    let listen = if o.listen.is_empty() {
        file.listen.clone()
    } else {
        o.listen.clone()
    };
    let connect = if o.connect.is_empty() {
        file.connect.clone()
    } else {
        o.connect.clone()
    };
    if listen.is_empty() && connect.is_empty() {
        return Err(err(
            "listen/connect",
            "(none)",
            "give at least one endpoint: --listen quic/0.0.0.0:7447 on one host, --connect quic/HOST:7447 on the other",
        ));
    }
    let proto = if o.insecure { "tcp" } else { "quic" };
    for (field, eps) in [("listen", &listen), ("connect", &connect)] {
        for ep in eps {
            check_endpoint(field, ep, proto)?;
        }
    }
    let tls = match (o.insecure, file.tls) {
        (true, _) => None,
        (false, None) => {
            return Err(err(
                "[tls]",
                "(missing)",
                "the link is mutual TLS: name ca, certificate and private_key in the --config file (or pass --insecure for plain TCP on a trusted network)",
            ))
        }
        (false, Some(t)) => Some(resolve_tls(&t, &dir)?),
    };
    if !(100..=3_600_000).contains(&lease_ms) {
        return Err(err("lease", lease_ms, "must be 100..=3600000 ms"));
    }
    Ok(LinkConfig {
        listen,
        connect,
        tls,
        lease_ms,
    })
}

/// `PROTO/HOST:PORT` with the one protocol the mode allows: `quic/`
/// (TLS 1.3, mutual authentication) or, with `--insecure`, `tcp/`.
///
/// Zenoh's `tls/` link is refused: in zenoh 1.10 it reads and writes one
/// rustls connection from two tasks at once (eclipse-zenoh/zenoh#2557),
/// which under the bridge's traffic in both directions closes the link
/// ("handshake not complete") and loses what was in flight. Its `quic/`
/// link keeps the two directions on separate streams and takes the same
/// certificates.
pub fn check_endpoint(field: &str, ep: &str, proto: &str) -> Result<(), ConfigError> {
    let rule = if proto == "quic" {
        if ep.starts_with("tls/") {
            "must be quic/HOST:PORT: Zenoh's tls/ link loses messages when both directions carry traffic (eclipse-zenoh/zenoh#2557); quic/ is TLS 1.3 with the same certificates"
        } else {
            "must be quic/HOST:PORT (plain tcp/ only with --insecure)"
        }
    } else {
        "must be tcp/HOST:PORT with --insecure"
    };
    let Some((p, addr)) = ep.split_once('/') else {
        return Err(err(field, ep, rule));
    };
    let port_ok = addr
        .rsplit_once(':')
        .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
    if p != proto || !port_ok || addr.contains('#') || addr.contains('?') {
        return Err(err(field, ep, rule));
    }
    Ok(())
}

fn resolve_tls(t: &TlsFile, dir: &Path) -> Result<Tls, ConfigError> {
    let abs = |field: &str, p: &Path| -> Result<PathBuf, ConfigError> {
        let p = if p.is_absolute() {
            p.to_path_buf()
        } else {
            dir.join(p)
        };
        std::fs::File::open(&p)
            .map_err(|e| err(field, p.display(), format!("cannot be read: {e}")))?;
        Ok(p)
    };
    let key = abs("tls.private_key", &t.private_key)?;
    {
        use std::os::unix::fs::PermissionsExt;
        if let Ok(m) = std::fs::metadata(&key) {
            if m.permissions().mode() & 0o077 != 0 {
                eprintln!(
                    "tauguard-bridge: warning: tls.private_key {} is readable by others (mode {:o}): chmod 600 it",
                    key.display(),
                    m.permissions().mode() & 0o777
                );
            }
        }
    }
    if let Some(n) = &t.peer_name {
        if n.is_empty() || n.contains(['"', '\\']) {
            return Err(err(
                "tls.peer_name",
                n,
                "must be the non-empty common name of the other host's certificate",
            ));
        }
    }
    let tls = Tls {
        ca: abs("tls.ca", &t.ca)?,
        certificate: abs("tls.certificate", &t.certificate)?,
        private_key: key,
        verify_name: t.verify_name,
        peer_name: t.peer_name.clone(),
    };
    check_certificates(&tls)?;
    Ok(tls)
}

/// The PEM certificates in `path` (`field`'s file), each one parsed as
/// X.509: a file that is not one is refused here, naming it.
fn certificates(
    field: &str,
    path: &Path,
) -> Result<Vec<rustls::pki_types::CertificateDer<'static>>, ConfigError> {
    use rustls::pki_types::pem::PemObject;
    use rustls::pki_types::CertificateDer;
    let bad = |rule: String| err(field, path.display(), rule);
    let certs: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(path)
        .map_err(|e| bad(format!("cannot be read as PEM: {e}")))?
        .collect::<Result<_, _>>()
        .map_err(|e| bad(format!("is not a PEM certificate file: {e}")))?;
    if certs.is_empty() {
        return Err(bad(
            "holds no PEM certificate (no -----BEGIN CERTIFICATE----- block)".into(),
        ));
    }
    for (i, c) in certs.iter().enumerate() {
        rustls::server::ParsedCertificate::try_from(c).map_err(|e| {
            bad(format!(
                "certificate {} is not a valid X.509 certificate: {e}",
                i + 1
            ))
        })?;
    }
    Ok(certs)
}

/// Read and check the link's certificates at start: the CA's and this
/// host's parse, the private key parses, and it is the key of this host's
/// certificate. Zenoh reads them only when the link connects: a garbage
/// certificate, or one paired with another host's key, made both bridges
/// wait out `--connect-timeout` and exit 10 (link lost), not 2.
pub fn check_certificates(t: &Tls) -> Result<(), ConfigError> {
    use rustls::pki_types::pem::PemObject;
    use rustls::pki_types::PrivateKeyDer;
    let mut roots = rustls::RootCertStore::empty();
    for c in certificates("tls.ca", &t.ca)? {
        roots.add(c).map_err(|e| {
            err(
                "tls.ca",
                t.ca.display(),
                format!("is not a CA certificate that can be trusted: {e}"),
            )
        })?;
    }
    let chain = certificates("tls.certificate", &t.certificate)?;
    let key = PrivateKeyDer::from_pem_file(&t.private_key).map_err(|e| {
        err(
            "tls.private_key",
            t.private_key.display(),
            format!("is not a PEM private key: {e}"),
        )
    })?;
    let signer = rustls::crypto::ring::sign::any_supported_type(&key).map_err(|e| {
        err(
            "tls.private_key",
            t.private_key.display(),
            format!("is not a key the link can sign with: {e}"),
        )
    })?;
    use rustls::{Error, InconsistentKeys};
    match rustls::sign::CertifiedKey::new(chain, signer).keys_match() {
        // A key that cannot tell its public half is not a mismatch (as
        // rustls's own `CertifiedKey::from_der` takes it).
        Ok(()) | Err(Error::InconsistentKeys(InconsistentKeys::Unknown)) => Ok(()),
        Err(Error::InconsistentKeys(_)) => Err(err(
            "tls.private_key",
            t.private_key.display(),
            format!(
                "is not the key of tls.certificate {}: the certificate carries another key's public half (a certificate paired with another host's key)",
                t.certificate.display()
            ),
        )),
        Err(e) => Err(err(
            "tls.private_key",
            t.private_key.display(),
            format!("cannot be used with tls.certificate {}: {e}", t.certificate.display()),
        )),
    }
}

/// The Zenoh configuration of a link for the keys of `run_id`: peer mode,
/// multicast and gossip scouting off, the endpoints, the lease, mutual TLS
/// (and, with `peer_name`, access control to this run's keys for that
/// certificate's holder only).
pub fn zenoh_json(link: &LinkConfig, run_id: &str) -> serde_json::Value {
    let mut c = json!({
        "mode": "peer",
        "listen": { "endpoints": link.listen },
        "connect": {
            "endpoints": link.connect,
            // Keep trying (the other host may start later) and come back
            // quickly after a link loss.
            "timeout_ms": -1,
            "exit_on_failure": false,
            "retry": { "period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2 },
        },
        "scouting": {
            "multicast": { "enabled": false },
            "gossip": { "enabled": false },
        },
        "transport": {
            "link": {
                "tx": { "lease": link.lease_ms, "keep_alive": 4 },
            },
            "shared_memory": { "enabled": false },
        },
    });
    if let Some(t) = &link.tls {
        c["transport"]["link"]["protocols"] = json!(["quic"]);
        c["transport"]["link"]["tls"] = json!({
            "root_ca_certificate": t.ca,
            "listen_certificate": t.certificate,
            "listen_private_key": t.private_key,
            "connect_certificate": t.certificate,
            "connect_private_key": t.private_key,
            "enable_mtls": true,
            "verify_name_on_connect": t.verify_name,
            "close_link_on_expiration": true,
        });
        if let Some(peer) = &t.peer_name {
            c["access_control"] = json!({
                "enabled": true,
                "default_permission": "deny",
                "rules": [{
                    "id": "this-run",
                    "messages": ["put", "delete", "declare_subscriber", "query", "reply",
                                 "declare_queryable", "liveliness_token", "liveliness_query",
                                 "declare_liveliness_subscriber"],
                    "flows": ["ingress", "egress"],
                    "permission": "allow",
                    "key_exprs": [format!("tauguard/{run_id}/**")],
                }],
                "subjects": [{ "id": "the-other-host", "cert_common_names": [peer] }],
                "policies": [{ "rules": ["this-run"], "subjects": ["the-other-host"] }],
            });
        }
    } else {
        c["transport"]["link"]["protocols"] = json!(["tcp"]);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_must_be_of_the_mode_s_protocol() {
        assert!(check_endpoint("listen", "quic/0.0.0.0:7447", "quic").is_ok());
        assert!(check_endpoint("connect", "quic/[::1]:7447", "quic").is_ok());
        assert!(check_endpoint("connect", "tcp/10.0.0.1:7447", "tcp").is_ok());
        let e = check_endpoint("connect", "tcp/10.0.0.1:7447", "quic").unwrap_err();
        assert_eq!(e.field, "connect");
        assert!(e.to_string().contains("--insecure"), "{e}");
        let e = check_endpoint("connect", "tls/10.0.0.1:7447", "quic").unwrap_err();
        assert!(e.to_string().contains("2557"), "{e}");
        for bad in [
            "quic/host",
            "quic/:7447",
            "host:7447",
            "quic/h:99999",
            "quic/h:1#x",
        ] {
            assert!(check_endpoint("listen", bad, "quic").is_err(), "{bad}");
        }
    }

    #[test]
    fn without_tls_and_without_insecure_it_refuses() {
        let o = Overrides {
            listen: vec!["quic/0.0.0.0:7447".into()],
            ..Overrides::default()
        };
        let e = load(&o, 10_000).unwrap_err();
        assert_eq!(e.field, "[tls]");
        let o = Overrides {
            insecure: true,
            ..o
        };
        let e = load(&o, 10_000).unwrap_err();
        assert_eq!(e.field, "listen");
        let o = Overrides {
            listen: vec!["tcp/0.0.0.0:7447".into()],
            ..o
        };
        let c = load(&o, 10_000).unwrap();
        assert!(c.tls.is_none());
        let z = zenoh_json(&c, "r");
        assert_eq!(z["scouting"]["multicast"]["enabled"], json!(false));
        assert_eq!(z["scouting"]["gossip"]["enabled"], json!(false));
        assert!(load(&Overrides::default(), 10_000).is_err());
    }
}
