//! `protocol/protocol.json` is exactly what the Rust types describe (regenerate it with
//! `SABIR_BLESS=1 cargo test -p sabir-protocol --test description`), and its layouts agree with
//! the compiler's: every payload's fields cover its bytes in order, without overlap.

use std::path::Path;

use sabir_protocol::description::{describe, describe_json};

fn committed() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("protocol.json")
}

#[test]
fn the_committed_description_is_the_generated_one() {
    let generated = describe_json();
    if std::env::var("SABIR_BLESS").as_deref() == Ok("1") {
        std::fs::write(committed(), &generated).unwrap();
    }
    let on_disk = std::fs::read_to_string(committed()).unwrap_or_default();
    assert!(
        on_disk == generated,
        "protocol/protocol.json is stale: run `SABIR_BLESS=1 cargo test -p sabir-protocol --test description`"
    );
}

fn scalar_size(ty: &str) -> usize {
    match ty {
        "u8" => 1,
        "u16" => 2,
        "u32" | "f32" => 4,
        "u64" | "f64" => 8,
        "MessageHeader" => 32,
        other => panic!("unknown field type {other}"),
    }
}

#[test]
fn every_payloads_fields_cover_its_bytes_in_order() {
    let d = describe();
    let payloads = d["payloads"].as_object().unwrap();
    assert_eq!(payloads.len(), 13);
    for (name, p) in payloads {
        let size = p["size"].as_u64().unwrap() as usize;
        let align = p["align"].as_u64().unwrap() as usize;
        let mut end = 0usize;
        for f in p["fields"].as_array().unwrap() {
            let offset = f["offset"].as_u64().unwrap() as usize;
            let ty = f["type"].as_str().unwrap();
            let count = f["count"].as_u64().unwrap() as usize;
            assert!(
                offset >= end,
                "{name}.{}: overlaps the field before",
                f["name"]
            );
            assert!(
                offset - end < 8,
                "{name}.{}: a gap of {} bytes",
                f["name"],
                offset - end
            );
            end = offset + scalar_size(ty) * count;
        }
        assert!(
            end <= size && size - end < align,
            "{name}: fields end at {end} of {size}"
        );
        if name != "MessageHeader" {
            assert!(
                p["type_name"].as_str().unwrap().starts_with("sabir::"),
                "{name}"
            );
        }
    }
}

#[test]
fn the_state_vector_lists_every_variable_with_its_source() {
    let d = describe();
    let v = d["state_vector"].as_array().unwrap();
    assert_eq!(v.len(), sabir_protocol::schema::STATE_LEN);
    assert_eq!(v[5]["source"], "HardwareSample.joint_speed[0]");
    assert_eq!(v[10]["source"], "HardwareSample.motor_torque[0]");
    assert_eq!(v[15]["source"], "SoftwareSample.values[0]");
    assert_eq!(d["enums"]["AlarmKind"]["values"]["Detection"], 1);
}
