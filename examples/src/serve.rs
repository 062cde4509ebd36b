//! The `serve` line protocol: each line `t q1 q2 dq1 dq2` gets one line `u1 u2`.
//!
//! A malformed line (wrong field count, unparsable or non-finite number, bytes that are not
//! UTF-8 text, more than [`MAX_LINE_BYTES`]) is answered `0 0` with a message on the error
//! stream and serving goes on; a line `reset` resets the controller and gets no answer; end of
//! input ends serving. After each answer is flushed the controller's
//! [`Controller::after_output`] runs (the RTI preparation phase).

use crate::controller::Controller;
use std::io::{self, BufRead, Write};

/// Longest line read, in bytes without the newline: five numbers in any notation fit many
/// times over. A longer line is answered `0 0` and the rest of it is skipped unread into memory.
pub const MAX_LINE_BYTES: usize = 4096;
/// Most characters of an input field that an error message repeats.
pub const MAX_ECHO_CHARS: usize = 64;

/// Counts of what a `serve` session did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServeStats {
    /// Lines answered with the controller's torque.
    pub answered: usize,
    /// Malformed lines answered `0 0`.
    pub malformed: usize,
    /// `reset` lines.
    pub resets: usize,
}

/// `text`, cut to [`MAX_ECHO_CHARS`] characters (marked with `...` when cut).
pub fn excerpt(text: &str) -> String {
    match text.char_indices().nth(MAX_ECHO_CHARS) {
        None => text.to_string(),
        Some((end, _)) => format!("{}...", &text[..end]),
    }
}

/// Parse `t q1 q2 dq1 dq2` into the time and the state, or say what is wrong.
pub fn parse_line(line: &str) -> Result<(f64, [f64; 4]), String> {
    let fields: Vec<&str> = line.split_whitespace().collect();
    if fields.len() != 5 {
        return Err(format!(
            "expected 5 numbers `t q1 q2 dq1 dq2`, got {} fields",
            fields.len()
        ));
    }
    let mut v = [0.0; 5];
    for (i, f) in fields.iter().enumerate() {
        let x: f64 = f
            .parse()
            .map_err(|_| format!("field {} `{}` is not a number", i + 1, excerpt(f)))?;
        if !x.is_finite() {
            return Err(format!("field {} `{}` is not finite", i + 1, excerpt(f)));
        }
        v[i] = x;
    }
    Ok((v[0], [v[1], v[2], v[3], v[4]]))
}

/// What [`read_line`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineRead {
    /// A line (without its newline) is in the buffer.
    Line,
    /// The line was longer than the cap: the buffer holds its first bytes, the rest was skipped.
    TooLong,
    /// End of input.
    End,
}

/// Read one line of bytes into `buf` (cleared first, newline not kept), keeping at most `max`
/// bytes: the rest of a longer line is consumed and dropped, never buffered.
pub fn read_line<R: BufRead>(input: &mut R, buf: &mut Vec<u8>, max: usize) -> io::Result<LineRead> {
    buf.clear();
    let mut too_long = false;
    let mut any = false;
    loop {
        let chunk = match input.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if chunk.is_empty() {
            return Ok(match (any, too_long) {
                (false, _) => LineRead::End,
                (true, true) => LineRead::TooLong,
                (true, false) => LineRead::Line,
            });
        }
        any = true;
        let newline = chunk.iter().position(|&b| b == b'\n');
        let part = &chunk[..newline.unwrap_or(chunk.len())];
        let room = max.saturating_sub(buf.len());
        if part.len() > room {
            too_long = true;
        }
        buf.extend_from_slice(&part[..part.len().min(room)]);
        let used = newline.map_or(chunk.len(), |i| i + 1);
        input.consume(used);
        if newline.is_some() {
            return Ok(if too_long {
                LineRead::TooLong
            } else {
                LineRead::Line
            });
        }
    }
}

/// Serve `controller` on `input`/`output`, with diagnostics on `errors`, until end of input.
pub fn serve<R: BufRead, W: Write, E: Write>(
    controller: &mut dyn Controller,
    mut input: R,
    mut output: W,
    mut errors: E,
) -> io::Result<ServeStats> {
    let mut stats = ServeStats::default();
    let mut buf = Vec::with_capacity(MAX_LINE_BYTES);
    for n in 1.. {
        let parsed = match read_line(&mut input, &mut buf, MAX_LINE_BYTES)? {
            LineRead::End => break,
            LineRead::TooLong => Err(format!("longer than {MAX_LINE_BYTES} bytes")),
            LineRead::Line => match std::str::from_utf8(&buf) {
                Err(_) => Err("not UTF-8 text".to_string()),
                Ok(text) if text.trim() == "reset" => {
                    controller.reset();
                    stats.resets += 1;
                    continue;
                }
                Ok(text) => parse_line(text.trim()),
            },
        };
        let u = match parsed {
            Ok((t, x)) => {
                let u = controller.control(&x, t);
                if u.iter().all(|v| v.is_finite()) {
                    stats.answered += 1;
                    u
                } else {
                    writeln!(errors, "line {n}: controller returned {u:?}; answering 0 0")?;
                    stats.malformed += 1;
                    [0.0; 2]
                }
            }
            Err(e) => {
                writeln!(errors, "line {n}: {e}; answering 0 0")?;
                stats.malformed += 1;
                [0.0; 2]
            }
        };
        writeln!(output, "{} {}", u[0], u[1])?;
        output.flush()?;
        controller.after_output();
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::State;

    /// Echoes `(t, q1)` as torque; counts resets and preparations.
    #[derive(Default)]
    struct Echo {
        resets: usize,
        prepared: usize,
    }
    impl Controller for Echo {
        fn name(&self) -> String {
            "echo".into()
        }
        fn control(&mut self, x: &State, t: f64) -> [f64; 2] {
            [t, x[0]]
        }
        fn reset(&mut self) {
            self.resets += 1;
        }
        fn after_output(&mut self) {
            self.prepared += 1;
        }
    }

    #[test]
    fn scripted_session() {
        let input = "0 0.5 0 0 0\n\
                     0.002 1 2 3\n\
                     reset\n\
                     0.004 x 0 0 0\n\
                     0.006 -1.5 0 0 0\n\
                     0.008 nan 0 0 0\n\
                     \n\
                       0.01   2.25 0 0 0  \n";
        let mut c = Echo::default();
        let (mut out, mut err) = (vec![], vec![]);
        let stats = serve(&mut c, input.as_bytes(), &mut out, &mut err).unwrap();
        let out = String::from_utf8(out).unwrap();
        assert_eq!(
            out.lines().collect::<Vec<_>>(),
            [
                "0 0.5",
                "0 0",
                "0 0",
                "0.006 -1.5",
                "0 0",
                "0 0",
                "0.01 2.25"
            ]
        );
        assert_eq!(
            stats,
            ServeStats {
                answered: 3,
                malformed: 4,
                resets: 1
            }
        );
        assert_eq!(c.resets, 1);
        assert_eq!(c.prepared, 7);
        let err = String::from_utf8(err).unwrap();
        assert_eq!(err.lines().count(), 4);
        assert!(err.contains("line 2: expected 5 numbers"), "{err}");
        assert!(err.contains("line 4: field 2 `x` is not a number"), "{err}");
        assert!(err.contains("line 6: field 2 `nan` is not finite"), "{err}");
    }
    fn session(input: &[u8]) -> (Vec<String>, String, ServeStats) {
        let mut c = Echo::default();
        let (mut out, mut err) = (vec![], vec![]);
        let stats = serve(&mut c, input, &mut out, &mut err).unwrap();
        let out = String::from_utf8(out).unwrap();
        let lines = out.lines().map(String::from).collect();
        (lines, String::from_utf8(err).unwrap(), stats)
    }

    #[test]
    fn binary_bytes_get_0_0_and_serving_goes_on() {
        let (lines, err, stats) =
            session(b"0 0.5 0 0 0\n\xff\xfe\x00\x80 1 2\n0.002 1 0 0 0\n0.004 \xc3( 0 0 0");
        assert_eq!(lines, ["0 0.5", "0 0", "0.002 1", "0 0"]);
        assert_eq!(stats.answered, 2);
        assert_eq!(stats.malformed, 2);
        assert!(err.contains("line 2: not UTF-8 text"), "{err}");
        assert!(err.contains("line 4: not UTF-8 text"), "{err}");
    }

    #[test]
    fn over_long_lines_get_0_0_and_are_skipped() {
        let mut input = vec![b'7'; 3 * MAX_LINE_BYTES];
        input.extend_from_slice(b"\n0.002 1 0 0 0\n");
        // A valid line of exactly the cap is still read.
        let mut exact = b"0.004 2 0 0 0".to_vec();
        exact.resize(MAX_LINE_BYTES, b' ');
        input.extend_from_slice(&exact);
        input.push(b'\n');
        // Over the cap by one byte, at the end of input without a newline.
        input.extend(std::iter::repeat_n(b' ', MAX_LINE_BYTES + 1));
        let (lines, err, stats) = session(&input);
        assert_eq!(lines, ["0 0", "0.002 1", "0.004 2", "0 0"]);
        assert_eq!(stats.malformed, 2);
        assert!(err.contains("line 1: longer than 4096 bytes"), "{err}");
        assert!(err.contains("line 4: longer than 4096 bytes"), "{err}");
        assert!(err.len() < 200, "{err}");
    }

    #[test]
    fn the_rest_of_a_long_line_is_not_buffered() {
        let mut input = vec![b'x'; 1 << 20];
        input.extend_from_slice(b"\nok\n");
        // A small read buffer: the long line arrives in many chunks.
        let mut reader = io::BufReader::with_capacity(100, &input[..]);
        let mut buf = Vec::new();
        assert_eq!(
            read_line(&mut reader, &mut buf, 16).unwrap(),
            LineRead::TooLong
        );
        assert_eq!(buf, b"xxxxxxxxxxxxxxxx");
        assert!(buf.capacity() < 1024, "{}", buf.capacity());
        assert_eq!(
            read_line(&mut reader, &mut buf, 16).unwrap(),
            LineRead::Line
        );
        assert_eq!(buf, b"ok");
        assert_eq!(read_line(&mut reader, &mut buf, 16).unwrap(), LineRead::End);
    }

    #[test]
    fn error_messages_echo_a_bounded_excerpt() {
        let field = "é".repeat(1000);
        let (lines, err, _) = session(format!("0 {field} 0 0 0\n").as_bytes());
        assert_eq!(lines, ["0 0"]);
        assert!(
            err.contains(&format!("`{}...`", "é".repeat(MAX_ECHO_CHARS))),
            "{err}"
        );
        assert!(err.chars().count() < MAX_ECHO_CHARS + 80, "{err}");
        assert_eq!(excerpt("short"), "short");
    }
}
