//! The keyboard: what a key does in each mode. Pure (a key and the state in, the state changed
//! and at most one action to send out), so every binding is tested without a terminal.
//!
//! | mode | key | does |
//! |---|---|---|
//! | watch | `s`, space | STOP now (no confirmation) |
//! | watch | `i` | insert task form |
//! | watch | `m` | move form (from the reference now) |
//! | watch | `h` | return home (confirm) |
//! | watch | `r` / `t` / `a` | after a halt: resume / retract / abort (confirm) |
//! | watch | `A` | accept the monitor that publishes now (confirm) |
//! | watch | up, down | select an alarm |
//! | watch | `q`, Ctrl-C | quit |
//! | form | digits `.` `-` `e`, backspace | edit the field |
//! | form | tab, down / shift-tab, up | next / previous field |
//! | form | enter | submit (then confirm) |
//! | form | esc | cancel |
//! | confirm | `y` / any other key | send / cancel |
//!
//! Ctrl-C quits and space stops in every mode.

use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

use crate::action::{Action, NOT_OVER_THE_NETWORK};
use crate::form::{DEFAULT_INSERT, TaskForm};
use crate::state::{Answer, ConsoleState, Mode};

/// What a key asks of the console's loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Nothing beyond the state change.
    None,
    /// Send this action to the delegator.
    Send(Action),
    /// Quit.
    Quit,
}

/// Applies `key` to `state`.
pub fn handle(state: &mut ConsoleState, key: KeyEvent) -> Outcome {
    if key.kind == KeyEventKind::Release {
        return Outcome::None;
    }
    if key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c') {
        return Outcome::Quit;
    }
    // A stop must never wait for a mode: space stops from anywhere.
    if key.code == KeyCode::Char(' ') {
        state.mode = Mode::Watch;
        return Outcome::Send(Action::Stop);
    }
    let mode = std::mem::replace(&mut state.mode, Mode::Watch);
    match mode {
        Mode::Watch => watch_key(state, key),
        Mode::Form(mut form) => match key.code {
            KeyCode::Esc => Outcome::None,
            KeyCode::Enter => match form.submit() {
                Ok(action) => {
                    state.mode = Mode::Confirm(action);
                    Outcome::None
                }
                Err(_) => {
                    state.mode = Mode::Form(form);
                    Outcome::None
                }
            },
            code => {
                match code {
                    KeyCode::Tab | KeyCode::Down => form.move_focus(1),
                    KeyCode::BackTab | KeyCode::Up => form.move_focus(-1),
                    KeyCode::Backspace => form.backspace(),
                    KeyCode::Char(c) => form.type_char(c),
                    _ => {}
                }
                state.mode = Mode::Form(form);
                Outcome::None
            }
        },
        Mode::Confirm(action) => match key.code {
            KeyCode::Char('y') | KeyCode::Char('Y') => Outcome::Send(action),
            _ => Outcome::None,
        },
    }
}

fn watch_key(state: &mut ConsoleState, key: KeyEvent) -> Outcome {
    let confirm = |state: &mut ConsoleState, action: Action| {
        state.mode = Mode::Confirm(action);
        Outcome::None
    };
    // A remote rig takes stop and the decisions after a halt only: say so at once, rather
    // than open a form whose task could not be sent.
    let host_only = match key.code {
        KeyCode::Char('i') => Some("insert"),
        KeyCode::Char('m') => Some("move"),
        KeyCode::Char('h') => Some("return home"),
        KeyCode::Char('A') => Some("accept the monitor that publishes now"),
        _ => None,
    };
    if let Some(action) = host_only.filter(|_| state.remote) {
        state.take_answer(Answer {
            action: action.to_owned(),
            accepted: Some(false),
            message: NOT_OVER_THE_NETWORK.to_owned(),
        });
        return Outcome::None;
    }
    match key.code {
        KeyCode::Char('q') => Outcome::Quit,
        KeyCode::Char('s') => Outcome::Send(Action::Stop),
        KeyCode::Char('i') => {
            state.mode = Mode::Form(TaskForm::insert(DEFAULT_INSERT));
            Outcome::None
        }
        KeyCode::Char('m') => {
            let pose = state.robot.map_or([0.0; 5], |r| r.reference);
            state.mode = Mode::Form(TaskForm::moving(pose));
            Outcome::None
        }
        KeyCode::Char('h') => confirm(state, Action::Home),
        KeyCode::Char('r') => confirm(state, Action::Resume),
        KeyCode::Char('t') => confirm(state, Action::Retract),
        KeyCode::Char('a') => confirm(state, Action::Abort),
        KeyCode::Char('A') => confirm(state, Action::AcceptMonitor),
        KeyCode::Up => {
            state.move_selection(-1);
            Outcome::None
        }
        KeyCode::Down => {
            state.move_selection(1);
            Outcome::None
        }
        _ => Outcome::None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(code: KeyCode) -> KeyEvent {
        KeyEvent::new(code, KeyModifiers::NONE)
    }

    fn chars(state: &mut ConsoleState, text: &str) -> Vec<Outcome> {
        text.chars()
            .map(|c| handle(state, key(KeyCode::Char(c))))
            .collect()
    }

    #[test]
    fn an_insert_is_typed_confirmed_and_sent() {
        let mut s = ConsoleState::new("t");
        handle(&mut s, key(KeyCode::Char('i')));
        assert!(matches!(s.mode, Mode::Form(_)));
        // Depth: the sixth field; replace 16 by 17.5.
        for _ in 0..5 {
            handle(&mut s, key(KeyCode::Tab));
        }
        handle(&mut s, key(KeyCode::Backspace));
        handle(&mut s, key(KeyCode::Backspace));
        chars(&mut s, "17.5");
        assert_eq!(handle(&mut s, key(KeyCode::Enter)), Outcome::None);
        let expected = Action::Insert {
            entry: [95.0, 1.0, -1.0],
            yaw: 0.02,
            pitch: 0.0,
            depth: 17.5,
        };
        assert_eq!(s.mode, Mode::Confirm(expected));
        assert_eq!(
            handle(&mut s, key(KeyCode::Char('y'))),
            Outcome::Send(expected)
        );
        assert_eq!(s.mode, Mode::Watch);
    }

    #[test]
    fn a_bad_field_keeps_the_form_and_esc_or_another_key_cancels() {
        let mut s = ConsoleState::new("t");
        handle(&mut s, key(KeyCode::Char('i')));
        handle(&mut s, key(KeyCode::Backspace));
        handle(&mut s, key(KeyCode::Backspace));
        handle(&mut s, key(KeyCode::Backspace));
        handle(&mut s, key(KeyCode::Enter));
        let Mode::Form(f) = &s.mode else {
            panic!("the form stays open")
        };
        assert_eq!(f.error.as_ref().map(|e| e.0), Some(0));
        handle(&mut s, key(KeyCode::Esc));
        assert_eq!(s.mode, Mode::Watch);
        handle(&mut s, key(KeyCode::Char('h')));
        assert_eq!(s.mode, Mode::Confirm(Action::Home));
        assert_eq!(handle(&mut s, key(KeyCode::Char('n'))), Outcome::None);
        assert_eq!(s.mode, Mode::Watch);
    }

    #[test]
    fn stop_needs_no_confirmation_and_space_stops_from_any_mode() {
        let mut s = ConsoleState::new("t");
        assert_eq!(
            handle(&mut s, key(KeyCode::Char('s'))),
            Outcome::Send(Action::Stop)
        );
        handle(&mut s, key(KeyCode::Char('i')));
        assert_eq!(
            handle(&mut s, key(KeyCode::Char(' '))),
            Outcome::Send(Action::Stop)
        );
        assert_eq!(s.mode, Mode::Watch);
        handle(&mut s, key(KeyCode::Char('t')));
        assert_eq!(
            handle(&mut s, key(KeyCode::Char(' '))),
            Outcome::Send(Action::Stop)
        );
    }

    #[test]
    fn a_remote_console_refuses_at_once_what_the_network_does_not_take() {
        let mut s = ConsoleState::remote("rig-a", "tls/lab:7447");
        for c in ['i', 'm', 'h', 'A'] {
            assert_eq!(handle(&mut s, key(KeyCode::Char(c))), Outcome::None);
            assert_eq!(s.mode, Mode::Watch, "{c} opened a mode");
            let a = s.answer.as_ref().unwrap();
            assert_eq!(a.accepted, Some(false));
            assert_eq!(a.message, NOT_OVER_THE_NETWORK);
        }
        // What the network takes still works as on the rig's host.
        assert_eq!(
            handle(&mut s, key(KeyCode::Char('s'))),
            Outcome::Send(Action::Stop)
        );
        handle(&mut s, key(KeyCode::Char('t')));
        assert_eq!(
            handle(&mut s, key(KeyCode::Char('y'))),
            Outcome::Send(Action::Retract)
        );
    }

    #[test]
    fn q_and_ctrl_c_quit() {
        let mut s = ConsoleState::new("t");
        assert_eq!(handle(&mut s, key(KeyCode::Char('q'))), Outcome::Quit);
        handle(&mut s, key(KeyCode::Char('i')));
        assert_eq!(
            handle(
                &mut s,
                KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)
            ),
            Outcome::Quit
        );
    }
}
