//! Rendering tests: each screen drawn from fixed data (`sabir_console::fixtures`) on ratatui's
//! test backend and compared with the text in `tests/screens/` (characters only; colours are not
//! compared). `SABIR_BLESS=1 cargo test -p sabir-console --test screens` rewrites them after an
//! intended change: read the diff before committing.

use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

use sabir_console::fixtures;
use sabir_console::keys;
use sabir_console::state::{Answer, ConsoleState};
use sabir_console::view;

fn render(state: &ConsoleState, width: u16, height: u16) -> String {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    terminal.draw(|f| view::draw(f, state)).unwrap();
    let buffer = terminal.backend().buffer();
    let mut text = String::new();
    for y in 0..height {
        let line: String = (0..width)
            .map(|x| buffer[(x, y)].symbol().to_owned())
            .collect();
        text.push_str(line.trim_end());
        text.push('\n');
    }
    text
}

fn check(name: &str, state: &ConsoleState, width: u16, height: u16) {
    let got = render(state, width, height);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/screens")
        .join(format!("{name}.txt"));
    if std::env::var_os("SABIR_BLESS").is_some() {
        std::fs::write(&path, &got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (SABIR_BLESS=1 writes it)", path.display()));
    assert!(
        got == want,
        "screen `{name}` differs from {}:\n--- got\n{got}--- want\n{want}",
        path.display()
    );
}

#[test]
fn inserting_at_80_by_24() {
    let s = fixtures::inserting();
    let screen = render(&s, 80, 24);
    // What an operator must see, whatever the layout: the state, the motion, the needle, the
    // monitor, and the keys.
    for needle in [
        "state running",
        "motion Insert 5/8  42%",
        "tip (103.10, 1.16, -0.98) mm",
        "depth past the entry 8.10 mm",
        "alive",
        "score",
        "s STOP",
    ] {
        assert!(screen.contains(needle), "`{needle}` missing:\n{screen}");
    }
    check("inserting_80x24", &s, 80, 24);
}

#[test]
fn halted_by_an_alarm_names_the_motor_and_the_way_out() {
    let s = fixtures::halted();
    let screen = render(&s, 80, 24);
    for needle in [
        "HALTED",
        "Detection Critical Raised",
        "on motor rear1, onset tick 25812",
        "52.3 nats  motor_position_rear1 (rad)",
    ] {
        assert!(screen.contains(needle), "`{needle}` missing:\n{screen}");
    }
    check("halted_80x24", &s, 80, 24);
    check("halted_120x40", &s, 120, 40);
}

#[test]
fn the_insert_form_and_its_confirmation() {
    let mut s = fixtures::inserting();
    keys::handle(
        &mut s,
        KeyEvent::new(KeyCode::Char('i'), KeyModifiers::NONE),
    );
    let screen = render(&s, 80, 24);
    for needle in ["Insert task", "> entry x 95", "depth", "16", "enter submit"] {
        assert!(screen.contains(needle), "`{needle}` missing:\n{screen}");
    }
    check("insert_form_80x24", &s, 80, 24);
    keys::handle(&mut s, KeyEvent::new(KeyCode::Enter, KeyModifiers::NONE));
    let screen = render(&s, 80, 24);
    assert!(
        screen.contains("insert at (95.0, 1.0, -1.0) mm"),
        "the confirmation:\n{screen}"
    );
}

#[test]
fn a_refusal_is_shown_with_its_reason() {
    let mut s = fixtures::inserting();
    s.take_answer(Answer {
        action: "insert at (150.0, 1.0, -1.0) mm".into(),
        accepted: Some(false),
        message: "the entry point is outside the workspace".into(),
    });
    let screen = render(&s, 80, 24);
    assert!(screen.contains("REFUSED"), "{screen}");
    assert!(screen.contains("refused: the entry point"), "{screen}");
}

#[test]
fn a_silent_monitor_and_an_absent_controller_say_so() {
    let mut s = ConsoleState::new("sabir");
    s.controller_error = Some("no answer from the controller at /run/sabir/operator.sock".into());
    let screen = render(&s, 80, 24);
    for needle in [
        "no answer from the controller",
        "SILENT",
        "no status from the monitor",
        "no alarm",
    ] {
        assert!(screen.contains(needle), "`{needle}` missing:\n{screen}");
    }
    check("nothing_running_80x24", &s, 80, 24);
}
