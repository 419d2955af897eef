//! The workspace's layering, held: a crate's normal dependencies on crates of ours point only
//! down the layers, and the DBN library depends on no crate of ours (it is robot-agnostic).
//! Dev-dependencies may point anywhere: a lower crate's tests may start a higher crate's binaries.

use std::collections::BTreeMap;

/// The layers, bottom first. A crate may depend on crates of lower layers only.
/// The controller and the simulated plant share a layer, so neither links the other: both stand
/// on the robot's description, and only the lab closes the loop between them in one process.
const LAYERS: [(&str, u32); 12] = [
    ("sabir-protocol", 0),
    ("sabir-config", 1),
    ("sabir-daemon-kit", 2),
    ("sabir-robot", 2),
    ("sim-plant", 3),
    ("controller", 3),
    ("models", 0),
    ("monitor", 4),
    ("sabir-lab", 5),
    ("sabir-console", 5),
    ("sabir-bridge", 4),
    ("sabir-e2e", 6),
];

/// Crates that depend on no crate of ours at all.
const STANDALONE: [&str; 1] = ["models"];

#[test]
fn no_crate_imports_up_the_layers() {
    let metadata = sabir_e2e::workspace_metadata();
    let layer: BTreeMap<&str, u32> = LAYERS.into_iter().collect();
    let packages = metadata["packages"].as_array().unwrap();
    let ours: Vec<&str> = packages
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    for name in &ours {
        assert!(
            layer.contains_key(name),
            "`{name}` is in the workspace but not in LAYERS: give it its layer"
        );
    }
    let mut wrong = Vec::new();
    for package in packages {
        let name = package["name"].as_str().unwrap();
        for dep in package["dependencies"].as_array().unwrap() {
            let target = dep["name"].as_str().unwrap();
            if dep["kind"].as_str() == Some("dev") || !ours.contains(&target) {
                continue;
            }
            if STANDALONE.contains(&name) {
                wrong.push(format!(
                    "{name} -> {target}: `{name}` depends on no crate of ours"
                ));
            } else if layer[target] >= layer[name] {
                wrong.push(format!(
                    "{name} (layer {}) -> {target} (layer {}): up or sideways",
                    layer[name], layer[target]
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layering:\n{}",
        wrong.join("\n")
    );
}
