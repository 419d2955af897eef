//! Certificates for tests and benches of Zenoh over TLS, made on the spot: a CA, and leaf
//! certificates it signs for `localhost` and `127.0.0.1`, each usable by a server and a client
//! (mutual TLS). A second, unrelated CA makes the certificates of a peer nobody trusts.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

/// A certificate authority that signs leaf certificates into a directory.
pub struct TestCa {
    dir: PathBuf,
    name: String,
    issuer: Issuer<'static, KeyPair>,
    ca_file: PathBuf,
}

/// A leaf's three files, as `--tls-ca --tls-cert --tls-key` take them.
#[derive(Debug, Clone)]
pub struct TlsTriple {
    /// The CA this leaf trusts (its own CA's certificate).
    pub ca: PathBuf,
    /// The leaf's certificate.
    pub cert: PathBuf,
    /// Its private key (mode 600).
    pub key: PathBuf,
}

impl TlsTriple {
    /// The three as command-line arguments.
    pub fn args(&self) -> Vec<String> {
        let s = |p: &Path| p.to_str().expect("a UTF-8 path").to_owned();
        vec![
            "--tls-ca".into(),
            s(&self.ca),
            "--tls-cert".into(),
            s(&self.cert),
            "--tls-key".into(),
            s(&self.key),
        ]
    }

    /// The three as `[bridge]` configuration lines.
    pub fn toml(&self) -> String {
        format!(
            "zenoh-tls-ca = \"{}\"\nzenoh-tls-cert = \"{}\"\nzenoh-tls-key = \"{}\"\n",
            self.ca.display(),
            self.cert.display(),
            self.key.display()
        )
    }
}

impl TestCa {
    /// A new CA named `name`, its certificate written to `dir/<name>-ca.pem`.
    pub fn new(dir: &Path, name: &str) -> Self {
        std::fs::create_dir_all(dir).expect("the certificates' directory");
        let key = KeyPair::generate().expect("a CA key");
        let mut params = CertificateParams::new(Vec::<String>::new()).expect("CA parameters");
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params
            .distinguished_name
            .push(DnType::CommonName, format!("{name} test CA"));
        params.key_usages = vec![
            KeyUsagePurpose::KeyCertSign,
            KeyUsagePurpose::CrlSign,
            KeyUsagePurpose::DigitalSignature,
        ];
        let cert = params.self_signed(&key).expect("the CA's certificate");
        let ca_file = dir.join(format!("{name}-ca.pem"));
        std::fs::write(&ca_file, cert.pem()).expect("writing the CA");
        Self {
            dir: dir.to_path_buf(),
            name: name.to_owned(),
            issuer: Issuer::new(params, key),
            ca_file,
        }
    }

    /// A leaf certificate with common name `common_name` for `localhost` and `127.0.0.1`,
    /// signed by this CA, and its key; written to `<dir>/<ca>-<common_name>.{pem,key}`.
    pub fn leaf(&self, common_name: &str) -> TlsTriple {
        let key = KeyPair::generate().expect("a leaf key");
        let mut params =
            CertificateParams::new(vec!["localhost".to_owned(), "127.0.0.1".to_owned()])
                .expect("leaf parameters");
        params
            .distinguished_name
            .push(DnType::CommonName, common_name);
        params.key_usages = vec![
            KeyUsagePurpose::DigitalSignature,
            KeyUsagePurpose::KeyEncipherment,
        ];
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let cert = params
            .signed_by(&key, &self.issuer)
            .expect("the leaf's certificate");
        let base = self.dir.join(format!("{}-{common_name}", self.name));
        let cert_file = base.with_extension("pem");
        let key_file = base.with_extension("key");
        std::fs::write(&cert_file, cert.pem()).expect("writing the certificate");
        std::fs::write(&key_file, key.serialize_pem()).expect("writing the key");
        std::fs::set_permissions(&key_file, std::fs::Permissions::from_mode(0o600))
            .expect("the key's mode");
        TlsTriple {
            ca: self.ca_file.clone(),
            cert: cert_file,
            key: key_file,
        }
    }
}
