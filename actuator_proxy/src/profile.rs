//! Length profiles for the proxy's command-line mode: a CSV file with a header
//! `t_s,l0_m,l1_m,...` (one column per actuator in chain order) and one row per time,
//! times strictly increasing. Between rows the lengths are interpolated linearly; before the
//! first row they are the first row's, after the last the last row's.

use std::path::Path;

/// Why a profile file is refused.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ProfileError {
    #[error("cannot read profile {path}: {reason}")]
    Read { path: String, reason: String },
    #[error("profile {path}, line {line}: {reason}")]
    Bad {
        path: String,
        line: usize,
        reason: String,
    },
}

/// A length profile.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    times_s: Vec<f64>,
    rows: Vec<Vec<f64>>,
    actuators: usize,
}

impl Profile {
    /// Parses CSV text; `origin` names it in errors; `actuators` is the rig's count and
    /// `[min_m, max_m]` the soft range every length must respect.
    pub fn parse(
        text: &str,
        origin: &str,
        actuators: usize,
        min_m: f64,
        max_m: f64,
    ) -> Result<Profile, ProfileError> {
        let bad = |line: usize, reason: String| ProfileError::Bad {
            path: origin.to_string(),
            line,
            reason,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let Some((hl, header)) = lines.next() else {
            return Err(bad(1, "empty file (expected a header t_s,l0_m,...)".into()));
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let mut expected = vec!["t_s".to_string()];
        expected.extend((0..actuators).map(|i| format!("l{i}_m")));
        if cols != expected {
            return Err(bad(
                hl,
                format!(
                    "header must be `{}` ({} actuators)",
                    expected.join(","),
                    actuators
                ),
            ));
        }
        let mut times_s = Vec::new();
        let mut rows = Vec::new();
        for (ln, line) in lines {
            let vals: Vec<&str> = line.split(',').map(str::trim).collect();
            if vals.len() != actuators + 1 {
                return Err(bad(
                    ln,
                    format!("{} values, expected {}", vals.len(), actuators + 1),
                ));
            }
            let mut nums = Vec::with_capacity(vals.len());
            for (c, v) in vals.iter().enumerate() {
                let x: f64 = v.parse().map_err(|_| {
                    bad(
                        ln,
                        format!("`{v}` in column {} is not a number", expected[c]),
                    )
                })?;
                if !x.is_finite() {
                    return Err(bad(ln, format!("column {} is not finite", expected[c])));
                }
                if c > 0 && !(min_m..=max_m).contains(&x) {
                    return Err(bad(
                        ln,
                        format!(
                            "{} = {x} m is outside the soft range [{min_m}, {max_m}] m",
                            expected[c]
                        ),
                    ));
                }
                nums.push(x);
            }
            let t = nums[0];
            if let Some(last) = times_s.last() {
                if t <= *last {
                    return Err(bad(ln, format!("t_s = {t} does not increase")));
                }
            } else if t < 0.0 {
                return Err(bad(ln, format!("t_s = {t} is negative")));
            }
            times_s.push(t);
            rows.push(nums[1..].to_vec());
        }
        if rows.is_empty() {
            return Err(bad(hl, "no data rows".into()));
        }
        Ok(Profile {
            times_s,
            rows,
            actuators,
        })
    }

    /// Reads and parses a file.
    pub fn load(
        path: &Path,
        actuators: usize,
        min_m: f64,
        max_m: f64,
    ) -> Result<Profile, ProfileError> {
        let text = std::fs::read_to_string(path).map_err(|e| ProfileError::Read {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::parse(&text, &path.display().to_string(), actuators, min_m, max_m)
    }

    /// Time of the last row.
    pub fn duration_s(&self) -> f64 {
        *self.times_s.last().unwrap_or(&0.0)
    }

    /// Lengths at `t_s` into `out` (`out.len()` = actuators).
    pub fn at(&self, t_s: f64, out: &mut [f64]) {
        let n = self.actuators.min(out.len());
        let k = self.times_s.partition_point(|t| *t <= t_s);
        if k == 0 {
            out[..n].copy_from_slice(&self.rows[0][..n]);
        } else if k >= self.times_s.len() {
            out[..n].copy_from_slice(&self.rows[self.rows.len() - 1][..n]);
        } else {
            let (t0, t1) = (self.times_s[k - 1], self.times_s[k]);
            let w = (t_s - t0) / (t1 - t0);
            for (i, o) in out[..n].iter_mut().enumerate() {
                *o = self.rows[k - 1][i] * (1.0 - w) + self.rows[k][i] * w;
            }
        }
    }

    /// Writes a profile as CSV text (tests and tools).
    pub fn to_csv(times_s: &[f64], rows: &[Vec<f64>]) -> String {
        let n = rows.first().map_or(0, Vec::len);
        let mut s = String::from("t_s");
        for i in 0..n {
            s.push_str(&format!(",l{i}_m"));
        }
        s.push('\n');
        for (t, r) in times_s.iter().zip(rows) {
            s.push_str(&format!("{t}"));
            for v in r {
                s.push_str(&format!(",{v}"));
            }
            s.push('\n');
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_interpolates() {
        let text = "t_s,l0_m,l1_m\n0,0.5,0.5\n1,0.6,0.4\n";
        let p = Profile::parse(text, "p.csv", 2, 0.4, 0.62).unwrap();
        let mut out = [0.0; 2];
        p.at(0.5, &mut out);
        assert!((out[0] - 0.55).abs() < 1e-12 && (out[1] - 0.45).abs() < 1e-12);
        p.at(5.0, &mut out);
        assert_eq!(out, [0.6, 0.4]);
        p.at(-1.0, &mut out);
        assert_eq!(out, [0.5, 0.5]);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = Profile::parse("t_s,l0_m\n0,0.5\n0,0.5\n", "p.csv", 1, 0.4, 0.62).unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
        let e = Profile::parse("t_s,l0_m\n0,0.7\n", "p.csv", 1, 0.4, 0.62).unwrap_err();
        assert!(
            e.to_string().contains("l0_m") && e.to_string().contains("soft range"),
            "{e}"
        );
        let e = Profile::parse("t_s,x\n", "p.csv", 1, 0.4, 0.62).unwrap_err();
        assert!(e.to_string().contains("header"), "{e}");
        let e = Profile::parse("t_s,l0_m\n0,abc\n", "p.csv", 1, 0.4, 0.62).unwrap_err();
        assert!(e.to_string().contains("not a number"), "{e}");
    }
}
