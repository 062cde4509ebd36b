//! The `serve` line protocol: each line `t q1 q2 dq1 dq2` gets one line `u1 u2`.
//!
//! A malformed line (wrong field count, unparsable or non-finite number) is answered `0 0` with a message
//! on the error stream and serving goes on; a line `reset` resets the controller and gets no answer;
//! end of input ends serving. After each answer is flushed the controller's
//! [`Controller::after_output`] runs (the RTI preparation phase).

use crate::controller::Controller;
use std::io::{self, BufRead, Write};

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
            .map_err(|_| format!("field {} `{f}` is not a number", i + 1))?;
        if !x.is_finite() {
            return Err(format!("field {} `{f}` is not finite", i + 1));
        }
        v[i] = x;
    }
    Ok((v[0], [v[1], v[2], v[3], v[4]]))
}

/// Serve `controller` on `input`/`output`, with diagnostics on `errors`, until end of input.
pub fn serve<R: BufRead, W: Write, E: Write>(
    controller: &mut dyn Controller,
    input: R,
    mut output: W,
    mut errors: E,
) -> io::Result<ServeStats> {
    let mut stats = ServeStats::default();
    for (n, line) in input.lines().enumerate() {
        let line = line?;
        let trimmed = line.trim();
        if trimmed == "reset" {
            controller.reset();
            stats.resets += 1;
            continue;
        }
        let u = match parse_line(trimmed) {
            Ok((t, x)) => {
                let u = controller.control(&x, t);
                if u.iter().all(|v| v.is_finite()) {
                    stats.answered += 1;
                    u
                } else {
                    writeln!(
                        errors,
                        "line {}: controller returned {u:?}; answering 0 0",
                        n + 1
                    )?;
                    stats.malformed += 1;
                    [0.0; 2]
                }
            }
            Err(e) => {
                writeln!(errors, "line {}: {e}; answering 0 0", n + 1)?;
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
}
