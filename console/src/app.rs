//! The console's loop: take what arrived, draw, wait up to 40 ms for a key (so it redraws at
//! about 25 Hz), act on it. The terminal is restored on every way out: q, Ctrl-C, SIGTERM, an
//! error, and a panic (ratatui's hook).

use std::io::IsTerminal;
use std::time::Duration;

use ratatui::crossterm::event::{self, Event};
use sabir_protocol::runtime::StopFlag;

use crate::error::ConsoleError;
use crate::feed::{Feed, Target};
use crate::keys::{self, Outcome};
use crate::state::ConsoleState;
use crate::view;

/// The longest wait for a key between two frames.
pub const FRAME: Duration = Duration::from_millis(40);

/// Runs the console of `target` on this terminal until the operator quits or `stop` is set.
pub fn run(target: &Target, stop: &StopFlag) -> Result<(), ConsoleError> {
    if !std::io::stdin().is_terminal() {
        return Err(ConsoleError::NotATerminal("standard input"));
    }
    if !std::io::stdout().is_terminal() {
        return Err(ConsoleError::NotATerminal("standard output"));
    }
    let (mut feed, mut state) = Feed::open(target)?;
    let mut terminal = ratatui::try_init()?;
    let result = run_loop(&mut terminal, &mut feed, &mut state, stop);
    ratatui::restore();
    result
}

fn run_loop(
    terminal: &mut ratatui::DefaultTerminal,
    feed: &mut Feed,
    state: &mut ConsoleState,
    stop: &StopFlag,
) -> Result<(), ConsoleError> {
    while !stop.is_set() {
        feed.poll(state)?;
        terminal.draw(|frame| view::draw(frame, state))?;
        let mut wait = FRAME;
        while event::poll(wait)? {
            wait = Duration::ZERO;
            if let Event::Key(key) = event::read()? {
                match keys::handle(state, key) {
                    Outcome::None => {}
                    Outcome::Send(action) => feed.send(action, state),
                    Outcome::Quit => return Ok(()),
                }
            }
        }
    }
    Ok(())
}
