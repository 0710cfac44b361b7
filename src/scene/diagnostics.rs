//! Errors that name their place: the file, the line and column, the field, and a "did you
//! mean" for a misspelt name.

use std::fmt;

/// An error in a scene file: where it is and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub file: String,
    /// 1-based line and column, when the error has a place in the file.
    pub at: Option<(usize, usize)>,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.at {
            Some((line, col)) => write!(f, "{}:{line}:{col}: {}", self.file, self.message),
            None => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for SceneError {}

/// The file being read, for placing errors in it.
pub(super) struct Ctx<'a> {
    pub(super) file: &'a str,
    pub(super) src: &'a str,
}

impl Ctx<'_> {
    fn place(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.src.len());
        let before = &self.src[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before.rfind('\n').map_or(offset, |i| offset - i - 1) + 1;
        (line, col)
    }

    pub(super) fn err<T>(
        &self,
        span: std::ops::Range<usize>,
        message: String,
    ) -> Result<T, SceneError> {
        Err(SceneError {
            file: self.file.to_string(),
            at: Some(self.place(span.start)),
            message,
        })
    }

    pub(super) fn err_here<T>(&self, message: String) -> Result<T, SceneError> {
        Err(SceneError {
            file: self.file.to_string(),
            at: None,
            message,
        })
    }
}

/// Edit distance, for "did you mean".
fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + (ca != cb) as usize)
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The closest of `candidates` to `word`, if it is close enough to be a likely typo.
pub fn nearest<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let limit = |c: &str| (c.len().max(word.len()) / 2).max(1);
    candidates
        .iter()
        // The distance is at least the difference in length: skip hopeless candidates
        // before the quadratic work (a hostile file may hold megabyte-long names).
        .filter(|c| c.len().abs_diff(word.len()) <= limit(c) && word.len() <= 256)
        .map(|c| (levenshtein(word, c), *c))
        .min()
        .filter(|&(d, c)| d <= limit(c))
        .map(|(_, c)| c)
}

/// A name for a message: long ones are cut, with their length.
pub(super) fn shown(name: &str) -> String {
    if name.chars().count() <= 64 {
        name.to_string()
    } else {
        let head: String = name.chars().take(48).collect();
        format!("{head}… ({} characters)", name.chars().count())
    }
}

/// Names between backticks in a serde message ("unknown field `x`, expected one of `a`, `b`").
fn backticked(msg: &str) -> Vec<&str> {
    msg.split('`').skip(1).step_by(2).collect()
}

/// Adds "did you mean" to serde's unknown-field and unknown-variant messages.
pub(super) fn with_suggestion(msg: &str) -> String {
    let first_line = msg.lines().next().unwrap_or(msg).trim_end();
    let first_line = if first_line.chars().count() > 300 {
        let head: String = first_line.chars().take(240).collect();
        format!("{head}… (message cut)")
    } else {
        first_line.to_string()
    };
    if first_line.starts_with("unknown field") || first_line.starts_with("unknown variant") {
        let names = backticked(&first_line);
        if let Some((word, rest)) = names.split_first()
            && let Some(best) = nearest(word, rest)
        {
            return format!("{first_line}; did you mean `{best}`?");
        }
    }
    first_line
}
