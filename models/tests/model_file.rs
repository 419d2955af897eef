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

/// `v8` relabelled as format `version` with its last `strip` body bytes removed.
fn older(v8: &[u8], version: u16, strip: usize) -> Vec<u8> {
    let body = &v8[file::HEADER_LEN..v8.len() - strip];
    let mut out = v8[..file::HEADER_LEN].to_vec();
    out[8..10].copy_from_slice(&version.to_le_bytes());
    out[20..28].copy_from_slice(&(body.len() as u64).to_le_bytes());
    out[28..32].copy_from_slice(&file::crc32(body).to_le_bytes());
    out.extend_from_slice(body);
    out
}

#[test]
fn files_of_formats_4_to_7_load_as_models_without_an_envelope_cusums_rate_or_relation_checks() {
    let m = model();
    assert!(m.envelope.is_none(), "no parameters, no envelope");
    assert!(m.group_cusum.is_none() && m.rate_check.is_none() && m.relation_check.is_none());
    let v8 = file::encode(&m);
    // Format 7 is format 8 without the relation checks, the body's last field (`None`: one 0
    // byte); format 6 is format 7 without the rate checks, the field before it; format 5 is
    // format 6 without the group CUSUMs; format 4 is format 5 without the envelope.
    assert_eq!(&v8[v8.len() - 4..], &[0, 0, 0, 0]);
    assert_eq!(file::decode(&older(&v8, 7, 1), Some(&m.schema)).unwrap(), m);
    assert_eq!(file::decode(&older(&v8, 6, 2), Some(&m.schema)).unwrap(), m);
    assert_eq!(file::decode(&older(&v8, 5, 3), Some(&m.schema)).unwrap(), m);
    let mut v4 = older(&v8, 4, 4);
    assert_eq!(file::decode(&v4, Some(&m.schema)).unwrap(), m);
    // Format 3 is refused by name.
    v4[8..10].copy_from_slice(&3u16.to_le_bytes());
    let err = file::decode(&v4, None).unwrap_err();
    assert!(err.to_string().contains("version 3"), "{err}");
}

#[test]
fn relation_checks_round_trip_and_a_meaningless_one_is_refused() {
    use models::relation_check::{Relation, RelationCheck, RelationInput, RelationMoments};
    let mut m = model();
    // b against a (this state) and b's own last value: the training data's relation.
    let relations = vec![Relation {
        name: "b against a".into(),
        tag: 2,
        target: 1,
        inputs: vec![
            RelationInput {
                variable: 0,
                lag: 1,
            },
            RelationInput {
                variable: 1,
                lag: 1,
            },
        ],
    }];
    let mut t = Trajectory::new(2);
    for i in 0..2000 {
        let x = i as f64 * 0.01;
        t.push(&[x.sin(), 0.4 * (x - 0.01).sin() + 0.01 * (i % 7) as f64])
            .unwrap();
    }
    let fitted = RelationMoments::of_trajectory(&relations, &t)
        .fit(&relations)
        .expect("fits");
    let maxima: Vec<Vec<f64>> = (0..25).map(|r| vec![0.5 + r as f64 * 0.01]).collect();
    m.relation_check = RelationCheck::calibrate(&fitted, 50, 1.5, &maxima);
    assert!(m.relation_check.is_some());
    assert_eq!(file::decode(&file::encode(&m), Some(&m.schema)).unwrap(), m);
    let mut bad = m.clone();
    bad.relation_check.as_mut().unwrap().relations[0]
        .fitted
        .sigma = 0.0;
    let err = file::decode(&file::encode(&bad), None).unwrap_err();
    assert!(err.to_string().contains("relation checks"), "{err}");
    let mut bad = m.clone();
    bad.relation_check.as_mut().unwrap().relations[0]
        .fitted
        .relation
        .inputs[0]
        .variable = 9;
    let err = file::decode(&file::encode(&bad), None).unwrap_err();
    assert!(err.to_string().contains("index 9"), "{err}");
    let mut bad = m;
    bad.relation_check.as_mut().unwrap().relations[0]
        .fitted
        .relation
        .inputs[1]
        .lag = 2;
    let err = file::decode(&file::encode(&bad), None).unwrap_err();
    assert!(err.to_string().contains("lags 2"), "{err}");
}

#[test]
fn rate_checks_round_trip_and_a_meaningless_one_is_refused() {
    use models::rate_check::{RateCheck, RatePair};
    let mut m = model();
    let pairs = vec![RatePair {
        name: "a and its rate b".into(),
        tag: 3,
        value: 0,
        rate: 1,
    }];
    let maxima: Vec<Vec<f64>> = (0..25).map(|r| vec![1.0 + r as f64 * 0.01]).collect();
    m.rate_check = RateCheck::calibrate(&pairs, 100, 5e-4, 1.5, &maxima);
    assert!(m.rate_check.is_some());
    assert_eq!(file::decode(&file::encode(&m), Some(&m.schema)).unwrap(), m);
    let mut bad = m.clone();
    bad.rate_check.as_mut().unwrap().pairs[0].threshold = f64::NAN;
    let err = file::decode(&file::encode(&bad), None).unwrap_err();
    assert!(err.to_string().contains("rate checks"), "{err}");
    let mut bad = m;
    bad.rate_check.as_mut().unwrap().pairs[0].pair.rate = 9;
    let err = file::decode(&file::encode(&bad), None).unwrap_err();
    assert!(err.to_string().contains("index 9"), "{err}");
}

#[test]
fn group_cusums_round_trip_and_a_meaningless_one_is_refused() {
    use models::group_cusum::{GroupCusum, GroupDefinition};
    let mut m = model();
    let groups = vec![GroupDefinition {
        name: "a and b".into(),
        tag: 7,
        variables: vec![0, 1],
    }];
    let series: Vec<Vec<f32>> = (0..140)
        .map(|r| {
            (0..500)
                .map(|i| ((i * 31 + r * 7) % 17) as f32 / 17.0 - 0.5)
                .collect()
        })
        .collect();
    m.group_cusum = GroupCusum::calibrate(&groups, 2.0, 0.01, &series);
    assert!(m.group_cusum.is_some());
    let bytes = file::encode(&m);
    assert_eq!(file::decode(&bytes, Some(&m.schema)).unwrap(), m);
    let mut bad = m.clone();
    bad.group_cusum.as_mut().unwrap().groups[0].sd = f64::NAN;
    let err = file::decode(&file::encode(&bad), None).unwrap_err();
    assert!(err.to_string().contains("group CUSUMs"), "{err}");
    let mut bad = m;
    bad.group_cusum.as_mut().unwrap().groups[0]
        .definition
        .variables = vec![5];
    let err = file::decode(&file::encode(&bad), None).unwrap_err();
    assert!(err.to_string().contains("index 5"), "{err}");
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
    // The checksum covers the body, not the header: a version damaged into an older readable
    // one (7 with bit 0 flipped is 6) would read the body as that format and drop the fields
    // the newer one added; the body must be consumed to its last byte.
    for version in file::OLDEST_READABLE_VERSION..file::FORMAT_VERSION {
        let mut bad = good.clone();
        bad[8..10].copy_from_slice(&version.to_le_bytes());
        let err = file::decode(&bad, None).unwrap_err();
        assert!(
            matches!(err, ModelFileError::BodyNotConsumed { version: v, .. } if v == version),
            "version {version}: {err}"
        );
        assert!(err.to_string().contains("damaged version"), "{err}");
    }
}

#[test]
fn crc32_matches_the_standard_check_value() {
    assert_eq!(file::crc32(b"123456789"), 0xCBF4_3926);
}
