//! Cells and table heads that several sections of `report.md` share (the main report and
//! the whole detector's section), so neither imports the other.

use crate::eval::inputs::event_kinds;

/// A time in ms to one decimal, "-" for none (NaN).
pub(crate) fn ms(v: f64) -> String {
    if v.is_nan() {
        "-".into()
    } else {
        format!("{v:.1}")
    }
}

/// The head of a table with a row per model and a column per event kind.
pub(crate) fn event_kinds_header() -> String {
    format!(
        "| model | {} |\n|---|{}\n",
        event_kinds().map(|k| k.name()).join(" | "),
        "---|".repeat(event_kinds().len())
    )
}
