//! Model files round-trip bit-identically, and each kind of corruption is refused with its own
//! error.

use models::file::{self, ModelFileError};
use models::{
    Dataset, DbnModel, Group, ModelKind, Schema, SearchSettings, Trajectory, VariableSpec,
};

fn schema(names: &[&str]) -> Schema {
    Schema::new(
        names
            .iter()
            .map(|n| VariableSpec {
                name: (*n).into(),
                group: Group::Hardware,
                unit: "1".into(),
            })
            .collect(),
    )
}

fn model() -> DbnModel {
    let mut data = Dataset::new(schema(&["a", "b"]));
    let mut t = Trajectory::new(2);
    let (mut a, mut b) = (0.3f64, -0.2f64);
    for i in 0..3000 {
        let na = 0.9 * a + 0.05 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
        let nb = 0.5 * b + 0.4 * a + 0.05 * ((i * 104_729 % 97) as f64 / 97.0 - 0.5);
        a = na;
        b = nb;
        t.push(&[a, b]).unwrap();
    }
    data.trajectories.push(t);
    let mut m = DbnModel::train(&data, ModelKind::Hs, &SearchSettings::default()).unwrap();
    m.tick_period_ns = 500_000;
    m
}

#[test]
fn save_and_load_give_bit_identical_scores() {
    let m = model();
    let dir = std::env::temp_dir().join(format!("models-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("m.dbn");
    file::save(&m, &path).unwrap();
    let back = file::load(&path, Some(&m.schema)).unwrap();
    assert_eq!(back, m);
    let (mut p1, mut p2) = (vec![0.0; 2], vec![0.0; 2]);
    let s1 = m.score(&[0.1, 0.2], &[0.12, 0.1], &mut p1);
    let s2 = back.score(&[0.1, 0.2], &[0.12, 0.1], &mut p2);
    assert_eq!(s1.to_bits(), s2.to_bits());
    assert!(
        !dir.join("m.tmp-write").exists(),
        "no temporary left behind"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_format_4_file_loads_as_a_model_without_an_envelope() {
    let m = model();
    assert!(m.envelope.is_none(), "no parameters, no envelope");
    let v5 = file::encode(&m);
    // Format 4 is format 5 without the envelope, the body's last field (`None`: one 0 byte).
    let body = &v5[file::HEADER_LEN..v5.len() - 1];
    assert_eq!(v5[v5.len() - 1], 0);
    let mut v4 = v5[..file::HEADER_LEN].to_vec();
    v4[8..10].copy_from_slice(&4u16.to_le_bytes());
    v4[20..28].copy_from_slice(&(body.len() as u64).to_le_bytes());
    v4[28..32].copy_from_slice(&file::crc32(body).to_le_bytes());
    v4.extend_from_slice(body);
    assert_eq!(file::decode(&v4, Some(&m.schema)).unwrap(), m);
    // Format 3 is refused by name.
    v4[8..10].copy_from_slice(&3u16.to_le_bytes());
    let err = file::decode(&v4, None).unwrap_err();
    assert!(err.to_string().contains("version 3"), "{err}");
}

#[test]
fn each_kind_of_corruption_has_its_own_error() {
    let m = model();
    let good = file::encode(&m);
    assert!(matches!(
        file::decode(&good[..10], None),
        Err(ModelFileError::Truncated { .. })
    ));
    assert!(matches!(
        file::decode(&good[..good.len() - 3], None),
        Err(ModelFileError::Truncated { .. })
    ));
    let mut bad = good.clone();
    bad[0] = b'X';
    assert!(matches!(
        file::decode(&bad, None),
        Err(ModelFileError::BadMagic)
    ));
    let mut bad = good.clone();
    bad[8] = 9;
    assert!(matches!(
        file::decode(&bad, None),
        Err(ModelFileError::UnsupportedVersion {
            got: 9,
            supported: file::FORMAT_VERSION
        })
    ));
    let mut bad = good.clone();
    let last = bad.len() - 1;
    bad[last] ^= 0x55;
    assert!(matches!(
        file::decode(&bad, None),
        Err(ModelFileError::Checksum { .. })
    ));
    let mut bad = good.clone();
    bad[10] = 2;
    assert!(matches!(
        file::decode(&bad, None),
        Err(ModelFileError::Inconsistent("model kind"))
    ));
    let other = schema(&["a", "c"]);
    let err = file::decode(&good, Some(&other)).unwrap_err();
    assert!(
        matches!(err, ModelFileError::SchemaMismatch { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("schema"));
    let missing = file::load(std::path::Path::new("/nonexistent/m.dbn"), None).unwrap_err();
    assert!(missing.to_string().contains("/nonexistent/m.dbn"));
}

#[test]
fn crc32_matches_the_standard_check_value() {
    assert_eq!(file::crc32(b"123456789"), 0xCBF4_3926);
}
