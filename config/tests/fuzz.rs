//! Property tests: the configuration loader never panics, whatever text it is given, and every
//! refusal is a typed error that names the file; valid documents with one value replaced by an
//! arbitrary one load or are refused, never crash.

use std::path::Path;

use proptest::prelude::*;

const ORIGIN: &str = "fuzz.toml";

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
        if let Err(e) = sabir_config::load_str(&text, Path::new(ORIGIN)) {
            prop_assert!(e.to_string().contains(ORIGIN), "{e}");
        }
    }

    #[test]
    fn arbitrary_bytes_as_text_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = sabir_config::load_str(&text, Path::new(ORIGIN));
    }

    #[test]
    fn one_value_of_the_default_file_replaced_never_panics(
        line in 0usize..400,
        value in prop_oneof![
            Just("-1".to_owned()),
            Just("1e400".to_owned()),
            Just("nan".to_owned()),
            Just("\"text\"".to_owned()),
            Just("[1, 2]".to_owned()),
            Just("9223372036854775807".to_owned()),
            "-?[0-9]{1,6}(\\.[0-9]{1,3})?",
        ],
    ) {
        let default = include_str!("../sabir.toml");
        let lines: Vec<&str> = default.lines().collect();
        let k = line % lines.len();
        let mut edited = String::new();
        for (i, l) in lines.iter().enumerate() {
            if i == k && l.contains(" = ") && !l.trim_start().starts_with('#') {
                let key = l.split(" = ").next().unwrap_or("");
                edited.push_str(&format!("{key} = {value}\n"));
            } else {
                edited.push_str(l);
                edited.push('\n');
            }
        }
        if let Err(e) = sabir_config::load_str(&edited, Path::new(ORIGIN)) {
            prop_assert!(e.to_string().contains(ORIGIN), "{e}");
        }
    }
}
