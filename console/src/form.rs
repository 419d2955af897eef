//! The task entry form: the parameters of an insert or a move, as text the operator edits, parsed
//! to a command only on submit. A value that is not a finite number names its field; everything
//! else (workspace, limits, depth) is the delegator's to judge, and its refusal is shown.

use crate::action::Action;

/// Which task the form is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FormKind {
    /// Insert the needle: entry x, y, z (mm), yaw, pitch (rad), depth (mm).
    Insert,
    /// Move the tip: x, y, z (mm), yaw, pitch (rad).
    Move,
}

/// One field: its label, unit and text.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// What it is.
    pub label: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// What the operator typed.
    pub text: String,
}

/// The form.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskForm {
    /// Insert or move.
    pub kind: FormKind,
    /// The fields, in order.
    pub fields: Vec<Field>,
    /// The field being edited.
    pub focus: usize,
    /// Why the last submit failed: the field and the reason.
    pub error: Option<(usize, String)>,
}

/// The demo's insert task (`scripts/demo.sh`): a form starts from it.
pub const DEFAULT_INSERT: [f64; 6] = [95.0, 1.0, -1.0, 0.02, 0.0, 16.0];

fn field(label: &'static str, unit: &'static str, value: f64) -> Field {
    Field {
        label,
        unit,
        text: format!("{value}"),
    }
}

impl TaskForm {
    /// An insert form filled with `values` (entry x, y, z, yaw, pitch, depth).
    pub fn insert(values: [f64; 6]) -> Self {
        let [x, y, z, yaw, pitch, depth] = values;
        Self {
            kind: FormKind::Insert,
            fields: vec![
                field("entry x", "mm", x),
                field("entry y", "mm", y),
                field("entry z", "mm", z),
                field("yaw", "rad", yaw),
                field("pitch", "rad", pitch),
                field("depth", "mm", depth),
            ],
            focus: 0,
            error: None,
        }
    }

    /// A move form filled with `pose` (x, y, z, yaw, pitch), for example the reference now.
    pub fn moving(pose: [f64; 5]) -> Self {
        let [x, y, z, yaw, pitch] = pose;
        let round = |v: f64, digits: i32| (v * 10f64.powi(digits)).round() / 10f64.powi(digits);
        Self {
            kind: FormKind::Move,
            fields: vec![
                field("x", "mm", round(x, 2)),
                field("y", "mm", round(y, 2)),
                field("z", "mm", round(z, 2)),
                field("yaw", "rad", round(yaw, 4)),
                field("pitch", "rad", round(pitch, 4)),
            ],
            focus: 0,
            error: None,
        }
    }

    /// Types a character into the focused field (only what a number can hold).
    pub fn type_char(&mut self, c: char) {
        if c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E') {
            self.fields[self.focus].text.push(c);
            self.error = None;
        }
    }

    /// Deletes the focused field's last character.
    pub fn backspace(&mut self) {
        self.fields[self.focus].text.pop();
        self.error = None;
    }

    /// Moves the focus by `delta` fields, wrapping.
    pub fn move_focus(&mut self, delta: isize) {
        let n = self.fields.len() as isize;
        self.focus = (self.focus as isize + delta).rem_euclid(n) as usize;
    }

    /// The action the form asks for, or (recorded in `error` too) the first field that is not a
    /// finite number.
    pub fn submit(&mut self) -> Result<Action, (usize, String)> {
        let mut values = Vec::with_capacity(self.fields.len());
        for (i, f) in self.fields.iter().enumerate() {
            match f.text.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                _ => {
                    let e = (i, format!("{}: `{}` is not a number", f.label, f.text));
                    self.error = Some(e.clone());
                    self.focus = i;
                    return Err(e);
                }
            }
        }
        Ok(match self.kind {
            FormKind::Insert => Action::Insert {
                entry: [values[0], values[1], values[2]],
                yaw: values[3],
                pitch: values[4],
                depth: values[5],
            },
            FormKind::Move => Action::Move {
                pose: [values[0], values[1], values[2], values[3], values[4]],
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_insert_submits_the_demo_task() {
        let mut f = TaskForm::insert(DEFAULT_INSERT);
        assert_eq!(
            f.submit(),
            Ok(Action::Insert {
                entry: [95.0, 1.0, -1.0],
                yaw: 0.02,
                pitch: 0.0,
                depth: 16.0
            })
        );
    }

    #[test]
    fn a_field_that_is_not_a_number_is_named_and_focused() {
        let mut f = TaskForm::insert(DEFAULT_INSERT);
        f.move_focus(-1);
        assert_eq!(f.focus, 5);
        f.backspace();
        f.backspace();
        f.type_char('x');
        f.type_char('-');
        let err = f.submit().unwrap_err();
        assert_eq!(err.0, 5);
        assert!(err.1.contains("depth"), "{}", err.1);
        f.move_focus(1);
        assert_eq!(f.focus, 0);
        let mut g = TaskForm::moving([1.0, 2.0, 3.0, 0.0, 0.0]);
        g.fields[2].text = "1e400".into();
        assert_eq!(g.submit().unwrap_err().0, 2);
    }
}
