//! Merging partial films: checked against each other (same scene, same settings, ranges
//! that neither overlap nor leave gaps between them), then added in sample order, so the
//! result does not depend on the order the files are given in. One file is held in memory
//! at a time.

use std::ops::Range;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use crate::film::Film;
use crate::partial::{Header, Partial};

/// What a merge made: the film; its header, covering the union of the ranges, when they
/// leave no gap between them; and the sample ranges of the render it lacks.
pub struct Merged {
    pub film: Film,
    pub header: Option<Header>,
    pub missing: Vec<Range<u32>>,
}

/// How films merge: the order to add them in, the gaps between their ranges, and the
/// samples of the render before and after them.
struct Plan {
    order: Vec<usize>,
    gaps: Vec<Range<u32>>,
    outside: Vec<Range<u32>>,
}

/// The plan for the films of `headers`, after checking them against the first; `Err`
/// names the files that do not fit: gaps between ranges unless `allow_gaps`.
fn plan(headers: &[(String, Header)], allow_gaps: bool) -> Result<Plan> {
    let Some((first_name, first)) = headers.first() else {
        bail!("nothing to merge: give at least one partial film");
    };
    for (name, h) in &headers[1..] {
        if h.scene != first.scene {
            bail!(
                "{name} and {first_name} are renders of different scenes (scene hashes {} and {})",
                h.scene,
                first.scene
            );
        }
        if h.settings != first.settings || h.splats != first.splats {
            bail!(
                "{name} and {first_name} have different settings: {}",
                differences(&h.settings, &first.settings)
            );
        }
    }
    let mut order: Vec<usize> = (0..headers.len()).collect();
    order.sort_by_key(|&i| headers[i].1.range);
    let mut gaps = Vec::new();
    let start = headers[order[0]].1.range[0];
    let mut next = start;
    let mut prev: Option<usize> = None;
    for &i in &order {
        let (name, h) = &headers[i];
        let [a, b] = h.range;
        if a < next {
            let p = &headers[prev.expect("a range before")];
            bail!(
                "{name} (samples {a}..{b}) overlaps {} (samples {}..{})",
                p.0,
                p.1.range[0],
                p.1.range[1]
            );
        }
        if a > next {
            gaps.push(next..a);
        }
        next = b;
        prev = Some(i);
    }
    if !gaps.is_empty() && !allow_gaps {
        bail!(
            "the films leave samples {} unrendered between them (--allow-gaps merges what \
             there is)",
            ranges(&gaps)
        );
    }
    let spp = first.settings.spp;
    let outside: Vec<Range<u32>> = [0..start, next..spp]
        .into_iter()
        .filter(|r| !r.is_empty())
        .collect();
    Ok(Plan {
        order,
        gaps,
        outside,
    })
}

/// The fields in which two settings differ, as `field a vs b`.
fn differences(a: &crate::partial::Settings, b: &crate::partial::Settings) -> String {
    let (a, b) = (
        serde_json::to_value(a).expect("settings serialise"),
        serde_json::to_value(b).expect("settings serialise"),
    );
    let (Some(a), Some(b)) = (a.as_object(), b.as_object()) else {
        return String::new();
    };
    let mut d: Vec<String> = a
        .iter()
        .filter(|(k, v)| b.get(*k) != Some(v))
        .map(|(k, v)| {
            format!(
                "{k} {v} vs {}",
                b.get(k).unwrap_or(&serde_json::Value::Null)
            )
        })
        .collect();
    if d.is_empty() {
        d.push("splats".into());
    }
    d.join(", ")
}

/// Ranges as `a..b, c..d`.
pub fn ranges(r: &[Range<u32>]) -> String {
    r.iter()
        .map(|r| format!("{}..{}", r.start, r.end))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Merges the partial films at `files`.
pub fn merge(files: &[PathBuf], allow_gaps: bool) -> Result<Merged> {
    let mut headers = Vec::with_capacity(files.len());
    for f in files {
        let name = f.display().to_string();
        let head = read_head(f)?;
        let header = Partial::header_of(&head, &name)?;
        // Sizes checked before any film is allocated: a header cannot ask for more memory
        // than its file holds.
        let len = std::fs::metadata(f)
            .with_context(|| format!("{name}: cannot read"))?
            .len();
        Partial::check_len(&head, &header, len, &name)?;
        headers.push((name.clone(), header));
    }
    let Plan {
        order,
        gaps,
        outside,
    } = plan(&headers, allow_gaps)?;
    let first = &headers[order[0]].1;
    let mut film = Film::new(first.settings.width, first.settings.height);
    // One buffer for every file: a fresh one each would fault in (and zero) its pages anew.
    let mut bytes = Vec::new();
    for &i in &order {
        let (name, header) = &headers[i];
        bytes.clear();
        std::fs::File::open(&files[i])
            .and_then(|mut f| std::io::Read::read_to_end(&mut f, &mut bytes))
            .with_context(|| format!("{name}: cannot read"))?;
        let checked = Partial::check(&bytes, name)?;
        if checked != *header {
            bail!("{name}: changed while being merged");
        }
        Partial::add_to(&bytes, header, &mut film);
    }
    let last = &headers[*order.last().expect("a film")].1;
    let header = gaps.is_empty().then(|| Header {
        range: [first.range[0], last.range[1]],
        light_paths: film.light_paths,
        invalid: film.invalid,
        ..first.clone()
    });
    let mut missing = gaps;
    missing.extend(outside);
    missing.sort_by_key(|r| r.start);
    Ok(Merged {
        film,
        header,
        missing,
    })
}

/// The first bytes of `path`, enough for its header.
fn read_head(path: &std::path::Path) -> Result<Vec<u8>> {
    use std::io::Read;
    let name = path.display();
    let mut f = std::fs::File::open(path).with_context(|| format!("{name}: cannot read"))?;
    let mut head = vec![0u8; 24];
    let got = f
        .read(&mut head)
        .with_context(|| format!("{name}: cannot read"))?;
    head.truncate(got);
    if got == 24 && Partial::is_partial(&head) {
        let h_len = u32::from_le_bytes(head[20..24].try_into().expect("four bytes")) as usize;
        let mut rest = Vec::new();
        f.take(h_len.min(1 << 20) as u64)
            .read_to_end(&mut rest)
            .with_context(|| format!("{name}: cannot read"))?;
        head.extend(rest);
    }
    Ok(head)
}
