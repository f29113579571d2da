//! Shared by the integration and the MPI test targets (each includes this file with `#[path]`):
//! a child signalled once its stderr shows a given line.

use std::io::{BufRead, BufReader};
use std::process::{Child, Output};
use std::time::Duration;

/// Reads `child`'s stderr line by line on a thread of its own, to its end (a closed pipe would
/// make detune's progress lines fail), calls `signal` on the child at the first line `at`
/// accepts (within two minutes of the last line), and waits for the child. Returns every line
/// of stderr and the child's output (its stdout; stderr is in the lines).
pub(crate) fn signal_at_line(
    mut child: Child,
    at: impl Fn(&str) -> bool,
    signal: impl FnOnce(&Child),
) -> (Vec<String>, Output) {
    let stderr = child.stderr.take().expect("the child's stderr is piped");
    let (lines, heard) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr)
            .lines()
            .map_while(std::io::Result::ok)
        {
            let _ = lines.send(line);
        }
    });
    let mut seen = Vec::new();
    while let Ok(line) = heard.recv_timeout(Duration::from_secs(120)) {
        let reached = at(&line);
        seen.push(line);
        if reached {
            signal(&child);
            break;
        }
    }
    let out = child.wait_with_output().expect("wait for the child");
    reader.join().expect("the stderr reader");
    seen.extend(heard.try_iter());
    (seen, out)
}
