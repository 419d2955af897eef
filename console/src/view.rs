//! Draws a [`ConsoleState`]: robot and task, monitor, the smoothed score against its threshold
//! over the last seconds, the alarms with the selected one in full, and a footer with the keys,
//! the form or confirmation, and the delegator's answer. Fits 80×24 and uses more room if given.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Borders, Chart, Dataset, GraphType, List, ListItem, ListState, Paragraph, Wrap,
};

use sabir_protocol::{AlarmState, MotionKind, Severity};

use crate::explain;
use crate::form::{FormKind, TaskForm};
use crate::state::{ConsoleState, Mode, MonitorLiveness, SCORE_HISTORY_S};

/// Draws the whole console into `frame`.
pub fn draw(frame: &mut Frame<'_>, state: &ConsoleState) {
    let area = frame.area();
    // While a task is entered the form takes the alarms' place (the chart stays).
    let [top, middle, bottom, footer] = match &state.mode {
        Mode::Form(form) => Layout::vertical([
            Constraint::Length(9),
            Constraint::Length(form.fields.len().div_ceil(2) as u16 + 3),
            Constraint::Min(3),
            Constraint::Length(4),
        ])
        .areas(area),
        _ => Layout::vertical([
            Constraint::Length(9),
            Constraint::Min(4),
            Constraint::Min(7),
            Constraint::Length(4),
        ])
        .areas(area),
    };
    let [robot, monitor] =
        Layout::horizontal([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(top);
    draw_robot(frame, robot, state);
    draw_monitor(frame, monitor, state);
    match &state.mode {
        Mode::Form(form) => {
            draw_form(frame, middle, form);
            draw_chart(frame, bottom, state);
        }
        _ => {
            draw_chart(frame, middle, state);
            draw_alarms(frame, bottom, state);
        }
    }
    draw_footer(frame, footer, state);
}

fn titled(title: String) -> Block<'static> {
    Block::default().borders(Borders::ALL).title(title)
}

fn bold(text: impl Into<String>) -> Span<'static> {
    Span::styled(text.into(), Style::default().add_modifier(Modifier::BOLD))
}

fn red(text: impl Into<String>) -> Span<'static> {
    Span::styled(
        text.into(),
        Style::default().fg(Color::Red).add_modifier(Modifier::BOLD),
    )
}

fn draw_robot(frame: &mut Frame<'_>, area: Rect, s: &ConsoleState) {
    let mut lines = Vec::new();
    if let Some(problem) = &s.link_problem {
        lines.push(Line::from(red(problem.clone())));
    }
    match &s.robot {
        None => {
            lines.push(Line::from(red("no answer from the controller")));
            if let Some(e) = &s.controller_error {
                lines.push(Line::from(e.clone()));
            }
        }
        Some(r) => {
            let state = match r.state {
                0 => bold("idle"),
                1 => bold("running"),
                2 => red("HALTED"),
                _ => red("unknown"),
            };
            let mut head = vec![
                Span::raw("state "),
                state,
                Span::raw(format!("  task {}", r.task_id)),
            ];
            head.push(Span::raw(format!("  done {}", r.completed_tasks)));
            lines.push(Line::from(head));
            let motion = match MotionKind::from_raw(r.phase) {
                Some(p) => format!(
                    "motion {p:?} {}/{} {:>3.0}% {}",
                    (r.step_index + 1).min(r.step_count),
                    r.step_count,
                    r.progress * 100.0,
                    progress_bar(r.progress, 12)
                ),
                None => "motion -".to_owned(),
            };
            lines.push(Line::from(motion));
            if let Some(fault) = r.fault_summary() {
                lines.push(Line::from(red(fault)));
            }
            if r.state != 2 {
                lines.push(Line::from(format!(
                    "ref ({:.2}, {:.2}, {:.2}) mm",
                    r.reference[0], r.reference[1], r.reference[2]
                )));
            }
            if let Some(n) = &s.needle {
                lines.push(Line::from(format!(
                    "tip ({:.2}, {:.2}, {:.2}) mm  force {:.2} N",
                    n.tip[0],
                    n.tip[1],
                    n.tip[2],
                    n.force_norm()
                )));
            } else {
                lines.push(Line::from("tip - (no software sample)"));
            }
            lines.push(Line::from(match s.depth_mm() {
                Some(d) => format!("depth past the entry {d:.2} mm"),
                None => "depth - (no task from this console)".to_owned(),
            }));
            if r.state == 2 {
                lines.push(Line::from(red(r.message().to_owned())));
                lines.push(Line::from(bold("r resume · t retract · a abort")));
            } else if let Some(refusal) = &s.last_refusal {
                lines.push(Line::from(vec![
                    red("refused: "),
                    Span::raw(refusal.clone()),
                ]));
            }
        }
    }
    frame.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: true })
            .block(titled(format!(" Robot · {} ", s.prefix))),
        area,
    );
}

fn progress_bar(p: f64, width: usize) -> String {
    let filled = ((p.clamp(0.0, 1.0) * width as f64).round() as usize).min(width);
    format!("[{}{}]", "#".repeat(filled), ".".repeat(width - filled))
}

fn draw_monitor(frame: &mut Frame<'_>, area: Rect, s: &ConsoleState) {
    let mut lines = Vec::new();
    let age = if s.heartbeat_age_ms.is_finite() {
        format!(" (heartbeat {:.0} ms ago)", s.heartbeat_age_ms)
    } else {
        " (no heartbeat)".to_owned()
    };
    lines.push(Line::from(vec![
        match s.liveness() {
            MonitorLiveness::Alive => bold("alive"),
            MonitorLiveness::Degraded => red("DEGRADED"),
            MonitorLiveness::Silent => red("SILENT"),
        },
        Span::raw(age),
    ]));
    if let Some(r) = &s.robot {
        lines.push(Line::from(match r.monitor_alive {
            1 => Span::raw("controller: it vouches"),
            2 => red("controller: new monitor, accept with A"),
            _ => red("controller: NOT vouching"),
        }));
    }
    match &s.status {
        Some(st) if s.status_age_ms < 1000.0 => {
            lines.push(Line::from(format!(
                "score {:.1} / threshold {:.1}",
                st.score, st.threshold
            )));
            lines.push(Line::from(if st.prediction_threshold.is_finite() {
                format!(
                    "prediction {:.1} / {:.1}",
                    st.prediction_score, st.prediction_threshold
                )
            } else {
                "prediction off".to_owned()
            }));
            lines.push(Line::from(format!(
                "p99 {} µs  lost {}  invalid {}",
                st.proc_p99_ns / 1000,
                st.samples_lost,
                st.invalid_samples
            )));
            lines.push(Line::from(format!("active alarms {}", s.active_alarms())));
        }
        _ => lines.push(Line::from(red("no status from the monitor"))),
    }
    frame.render_widget(
        Paragraph::new(lines).block(titled(" Monitor ".into())),
        area,
    );
}

fn draw_chart(frame: &mut Frame<'_>, area: Rect, s: &ConsoleState) {
    let points: Vec<(f64, f64)> = s.scores.iter().map(|&(t, v)| (t - s.now_s, v)).collect();
    let threshold = s.status.map_or(f64::NAN, |st| st.threshold);
    let line = [(-SCORE_HISTORY_S, threshold), (0.0, threshold)];
    let (mut lo, mut hi) = points
        .iter()
        .map(|p| p.1)
        .chain(threshold.is_finite().then_some(threshold))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.1).max(1.0);
    let (lo, hi) = (lo - pad, hi + pad);
    let mut datasets = vec![
        Dataset::default()
            .name("smoothed NLL")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::default().fg(Color::Cyan))
            .data(&points),
    ];
    if threshold.is_finite() {
        datasets.push(
            Dataset::default()
                .name("threshold")
                .marker(Marker::Dot)
                .graph_type(GraphType::Line)
                .style(Style::default().fg(Color::Red))
                .data(&line),
        );
    }
    let chart = Chart::new(datasets)
        .block(titled(format!(
            " Smoothed NLL (nats), the last {SCORE_HISTORY_S:.0} s to now; threshold dotted "
        )))
        .x_axis(Axis::default().bounds([-SCORE_HISTORY_S, 0.0]))
        .y_axis(
            Axis::default()
                .bounds([lo, hi])
                .labels([format!("{lo:.0}"), format!("{hi:.0}")]),
        );
    frame.render_widget(chart, area);
}

fn draw_alarms(frame: &mut Frame<'_>, area: Rect, s: &ConsoleState) {
    let [list_area, detail_area] =
        Layout::horizontal([Constraint::Percentage(45), Constraint::Percentage(55)]).areas(area);
    let items: Vec<ListItem<'_>> = s
        .alarms
        .iter()
        .map(|e| {
            let (kind, _, _) = explain::headline(&e.alarm);
            let severity = match Severity::from_raw(e.alarm.severity) {
                Some(Severity::Critical) => "crit",
                Some(Severity::Warning) => "warn",
                Some(Severity::Info) => "info",
                None => "?",
            };
            let state = match AlarmState::from_raw(e.alarm.state) {
                Some(AlarmState::Cleared) => "cleared",
                _ => "RAISED",
            };
            // The id is in the detail (a monitor numbers its alarms from a boot-time value);
            // the tick is the onset's.
            let text = format!("{kind:<10} {severity} {state:<7} {}", e.alarm.onset_tick);
            let style = if e.alarm.state == AlarmState::Cleared as u32 {
                Style::default().fg(Color::DarkGray)
            } else {
                Style::default().fg(Color::Red)
            };
            ListItem::new(Line::from(Span::styled(text, style)))
        })
        .collect();
    let empty = items.is_empty();
    let list = List::new(items)
        .block(titled(format!(" Alarms ({}) ", s.alarms.len())))
        .highlight_symbol("> ")
        .highlight_style(Style::default().add_modifier(Modifier::REVERSED));
    let mut list_state = ListState::default().with_selected((!empty).then_some(s.selected));
    frame.render_stateful_widget(list, list_area, &mut list_state);
    let detail: Vec<Line<'_>> = match s.selected_alarm() {
        None => vec![Line::from("no alarm")],
        Some(e) => {
            let a = &e.alarm;
            let (kind, severity, state) = explain::headline(a);
            let mut lines = vec![
                Line::from(bold(format!("#{} {kind} {severity} {state}", a.alarm_id))),
                Line::from(format!(
                    "on {}, onset tick {}",
                    explain::subject(a),
                    a.onset_tick
                )),
                Line::from(format!(
                    "score {:.1} vs threshold {:.1}",
                    a.score, a.threshold
                )),
            ];
            if a.horizon_ticks > 0 {
                let mut p = format!("horizon {} ticks", a.horizon_ticks);
                if a.lead_time_s.is_finite() {
                    p.push_str(&format!(", within {:.2} s", a.lead_time_s));
                }
                if a.predicted_deviation_mm.is_finite() {
                    p.push_str(&format!(", tip {:.2} mm off", a.predicted_deviation_mm));
                }
                lines.push(Line::from(p));
            }
            for c in explain::contributors(a) {
                lines.push(Line::from(format!(
                    "{:>7.1} nats  {} ({})",
                    c.nats, c.name, c.unit
                )));
            }
            lines
        }
    };
    frame.render_widget(
        Paragraph::new(detail)
            .wrap(Wrap { trim: true })
            .block(titled(" Selected alarm ".into())),
        detail_area,
    );
}

fn draw_footer(frame: &mut Frame<'_>, area: Rect, s: &ConsoleState) {
    let mut lines = Vec::new();
    let title;
    match &s.mode {
        Mode::Watch => {
            title = " Keys ".to_owned();
            lines.push(Line::from(if s.remote {
                "s STOP  r/t/a resume/retract/abort  q quit  (remote: tasks are entered on the rig)"
            } else {
                "s STOP  i insert  m move  h home  r/t/a resume/retract/abort  A accept  q quit"
            }));
        }
        Mode::Confirm(action) => {
            title = " Confirm ".to_owned();
            lines.push(Line::from(vec![
                bold(action.describe()),
                Span::raw("?  y: send, any other key: cancel"),
            ]));
        }
        Mode::Form(_) => {
            title = " Task ".to_owned();
            lines.push(Line::from(
                "tab/↑↓ next field  enter submit  esc cancel  space STOP",
            ));
        }
    }
    if let Some(a) = &s.answer {
        let verdict = match a.accepted {
            Some(true) => bold("accepted"),
            Some(false) => red("REFUSED"),
            None => red("NO ANSWER"),
        };
        lines.push(Line::from(vec![
            Span::raw(format!("{}: ", a.action)),
            verdict,
            Span::raw(format!(" {}", a.message)),
        ]));
    }
    frame.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: true })
            .block(titled(title)),
        area,
    );
}

fn draw_form(frame: &mut Frame<'_>, area: Rect, form: &TaskForm) {
    let cell = |i: usize| -> Vec<Span<'static>> {
        let Some(f) = form.fields.get(i) else {
            return Vec::new();
        };
        let focused = i == form.focus;
        let value = format!("{:<9}", f.text);
        vec![
            Span::raw(format!(
                "{}{:<8}",
                if focused { "> " } else { "  " },
                f.label
            )),
            if focused {
                Span::styled(value, Style::default().add_modifier(Modifier::REVERSED))
            } else {
                Span::raw(value)
            },
            Span::raw(format!(" {:<5}", f.unit)),
        ]
    };
    let rows = form.fields.len().div_ceil(2);
    let mut lines: Vec<Line<'_>> = (0..rows)
        .map(|r| {
            let mut spans = cell(r);
            spans.push(Span::raw("  "));
            spans.extend(cell(r + rows));
            Line::from(spans)
        })
        .collect();
    lines.push(Line::from(match &form.error {
        Some((_, e)) => red(e.clone()),
        None => Span::raw("the delegator validates the task when it is sent"),
    }));
    let title = match form.kind {
        FormKind::Insert => " Insert task ",
        FormKind::Move => " Move task ",
    };
    frame.render_widget(Paragraph::new(lines).block(titled(title.into())), area);
}
