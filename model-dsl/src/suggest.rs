//! "Did you mean ...?" for misspelt names.

/// The Levenshtein distance between two names, counted in characters.
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (above + 1)
                .min(row[j] + 1)
                .min(diagonal + usize::from(ca != cb));
            diagonal = above;
        }
    }
    row[b.len()]
}

/// The known names closest to `unknown`, if any is close enough to be a plausible misspelling.
///
/// A difference in case alone always counts (`cx` for `Cx`). Otherwise the edit distance must be
/// smaller than the name (every one-letter name is one edit from every other, which suggests
/// nothing) and at most a third of it, but at least one edit. Ties are all returned, in the order
/// the names were declared, so that the message can list them.
pub(crate) fn closest<'a>(unknown: &str, known: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
    let len = unknown.chars().count();
    let limit = (len / 3).max(1);
    let mut best: Option<usize> = None;
    let mut out: Vec<&'a str> = Vec::new();
    for name in known {
        if name == unknown {
            continue;
        }
        let d = if name.eq_ignore_ascii_case(unknown) {
            0
        } else {
            distance(unknown, name)
        };
        if d != 0 && (d >= len || d > limit) {
            continue;
        }
        match best {
            Some(b) if d > b => {}
            Some(b) if d == b => {
                if !out.contains(&name) {
                    out.push(name);
                }
            }
            _ => {
                best = Some(d);
                out.clear();
                out.push(name);
            }
        }
    }
    out.truncate(3);
    out
}

/// `"; did you mean `a` or `b`?"`, or nothing when no name is close.
pub(crate) fn did_you_mean<'a>(unknown: &str, known: impl IntoIterator<Item = &'a str>) -> String {
    let names = closest(unknown, known);
    match names.as_slice() {
        [] => String::new(),
        [one] => format!("; did you mean `{one}`?"),
        [init @ .., last] => {
            let init: Vec<String> = init.iter().map(|n| format!("`{n}`")).collect();
            format!("; did you mean {} or `{last}`?", init.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        assert_eq!(distance("kitten", "sitting"), 3);
        assert_eq!(distance("", "abc"), 3);
        assert_eq!(distance("Lx", "L"), 1);
    }

    #[test]
    fn suggestions() {
        let known = ["m", "L", "g", "Cx", "Cy", "theta", "params"];
        assert_eq!(closest("Lx", known), vec!["L", "Cx"]);
        assert_eq!(closest("cx", known), vec!["Cx"]);
        assert_eq!(closest("q", known), Vec::<&str>::new());
        assert_eq!(closest("thetta", known), vec!["theta"]);
        assert_eq!(closest("param", known), vec!["params"]);
        assert_eq!(did_you_mean("thet", known), "; did you mean `theta`?");
    }
}
