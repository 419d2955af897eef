//! Property tests: the model-file and recording decoders never panic on arbitrary or damaged
//! bytes, and always answer with a typed error.

use models::recording::{RecordingWriter, read};
use models::{
    Dataset, DbnModel, Group, ModelKind, Schema, SearchSettings, Trajectory, VariableSpec, file,
};
use proptest::prelude::*;

fn schema() -> Schema {
    Schema::new(
        ["a", "b"]
            .iter()
            .map(|n| VariableSpec {
                name: (*n).into(),
                group: Group::Hardware,
                unit: "1".into(),
            })
            .collect(),
    )
}

fn model_bytes() -> Vec<u8> {
    let mut data = Dataset::new(schema());
    let mut t = Trajectory::new(2);
    for i in 0..400 {
        let x = i as f64 * 0.05;
        t.push(&[x.sin(), x.cos() + 0.01 * (i % 7) as f64]).unwrap();
    }
    data.trajectories.push(t);
    let mut m = DbnModel::train(&data, ModelKind::Hs, &SearchSettings::default()).unwrap();
    m.tick_period_ns = 500_000;
    file::encode(&m)
}

fn recording_bytes() -> Vec<u8> {
    let dir = std::env::temp_dir().join(format!("fuzz-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("r.mcap");
    let mut w = RecordingWriter::create(&path, &schema(), 500_000, true).unwrap();
    for t in 0..50u64 {
        w.write_state(t, &[t as f64, 1.0]).unwrap();
        w.write_nll(t, 1.0, 1.0, &[0.5, 0.5]).unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    bytes
}

fn read_bytes(bytes: &[u8]) -> Result<(), models::recording::RecordingError> {
    let path = std::env::temp_dir().join(format!(
        "fuzz-{}-{:?}.mcap",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::write(&path, bytes).unwrap();
    let r = read(&path).map(|_| ());
    let _ = std::fs::remove_file(&path);
    r
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_bytes_are_not_a_model(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        prop_assert!(file::decode(&bytes, None).is_err());
    }

    #[test]
    fn a_damaged_model_file_is_refused(cut in 0usize..4000, flip in 0usize..4000, bit in 0u8..8) {
        let good = model_bytes();
        prop_assert!(file::decode(&good, None).is_ok());
        let mut flipped = good.clone();
        let i = flip % flipped.len();
        flipped[i] ^= 1 << bit;
        prop_assert!(file::decode(&flipped, None).is_err(), "a flipped bit at {i} went unnoticed");
        let truncated = &good[..cut % good.len()];
        prop_assert!(file::decode(truncated, None).is_err());
    }

    #[test]
    fn arbitrary_bytes_are_not_a_recording(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        prop_assert!(read_bytes(&bytes).is_err());
    }

    #[test]
    fn a_damaged_recording_never_panics(cut in 0usize..100_000, flip in 0usize..100_000, bit in 0u8..8) {
        let good = recording_bytes();
        let mut flipped = good.clone();
        let i = flip % flipped.len();
        flipped[i] ^= 1 << bit;
        let _ = read_bytes(&flipped);
        prop_assert!(read_bytes(&good[..cut % good.len()]).is_err(), "a truncated recording was read");
    }
}
