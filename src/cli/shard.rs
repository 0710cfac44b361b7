//! Which samples a shard renders: `--samples A..B`, or `--shard I/N` (shard I of N, from 0,
//! each a contiguous 1/N of the sample indices), or `--shard auto` from the scheduler's
//! environment: a Slurm job array (`SLURM_ARRAY_TASK_ID`, less `SLURM_ARRAY_TASK_MIN`, of
//! `SLURM_ARRAY_TASK_COUNT`) or a Kubernetes indexed job (`JOB_COMPLETION_INDEX` of
//! `--shards N`).

use std::ops::Range;

use anyhow::{Context, Result, bail};

/// Shard `i` of `n` of `spp` samples: `i·spp/n .. (i+1)·spp/n`.
pub fn nth(i: u32, n: u32, spp: u32) -> Range<u32> {
    let at = |k: u32| (k as u64 * spp as u64 / n as u64) as u32;
    at(i)..at(i + 1)
}

/// The range the flags ask for, of a render of `spp` samples per pixel; `None` for all.
pub fn range(
    samples: Option<&str>,
    shard: Option<&str>,
    shards: Option<u32>,
    spp: u32,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<Option<Range<u32>>> {
    if let Some(s) = samples {
        let (a, b) = two_numbers(
            s,
            "..",
            "--samples must be A..B",
            "(sample indices A to B-1)",
        )?;
        if a >= b || b > spp {
            bail!("--samples {a}..{b} must be a non-empty range within 0..{spp} (--spp {spp})");
        }
        return Ok(Some(a..b));
    }
    let Some(shard) = shard else {
        if shards.is_some() {
            bail!("--shards goes with --shard auto");
        }
        return Ok(None);
    };
    let (i, n) = if shard == "auto" {
        auto(shards, env)?
    } else {
        if shards.is_some() {
            bail!("--shards goes with --shard auto, not --shard I/N");
        }
        let what = "(shard I of N, from 0) or auto";
        two_numbers(shard, "/", "--shard must be I/N", what)?
    };
    if n == 0 || i >= n {
        bail!("--shard {i}/{n}: shards are numbered 0 to N-1, N at least 1");
    }
    if n > spp {
        bail!("--shard {i}/{n}: {n} shards of {spp} samples per pixel would leave some empty");
    }
    Ok(Some(nth(i, n, spp)))
}

/// The two whole numbers of `text` on either side of `sep`; errors start with `form` (what
/// the flag must look like), the first one naming what the numbers mean.
fn two_numbers(text: &str, sep: &str, form: &str, meaning: &str) -> Result<(u32, u32)> {
    let (a, b) = text
        .split_once(sep)
        .with_context(|| format!("{form} {meaning}, got {text:?}"))?;
    let num = |t: &str| {
        t.trim()
            .parse::<u32>()
            .with_context(|| format!("{form} with whole numbers, got {text:?}"))
    };
    Ok((num(a)?, num(b)?))
}

/// (I, N) from the scheduler's environment.
fn auto(shards: Option<u32>, env: &dyn Fn(&str) -> Option<String>) -> Result<(u32, u32)> {
    let var = |name: &str| -> Result<Option<u32>> {
        match env(name) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse::<u32>()
                .map(Some)
                .with_context(|| format!("--shard auto: {name}={v:?} is not a whole number")),
        }
    };
    if let (Some(id), Some(count)) = (var("SLURM_ARRAY_TASK_ID")?, var("SLURM_ARRAY_TASK_COUNT")?) {
        let min = var("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
        let i = id.checked_sub(min).with_context(|| {
            format!("--shard auto: SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}")
        })?;
        return Ok((i, count));
    }
    if let Some(i) = var("JOB_COMPLETION_INDEX")? {
        let n = shards.context(
            "--shard auto under a Kubernetes indexed job (JOB_COMPLETION_INDEX) needs --shards N",
        )?;
        return Ok((i, n));
    }
    bail!(
        "--shard auto found neither a Slurm job array (SLURM_ARRAY_TASK_ID, \
         SLURM_ARRAY_TASK_COUNT) nor a Kubernetes indexed job (JOB_COMPLETION_INDEX)"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_of(vars: &'static [(&'static str, &'static str)]) -> impl Fn(&str) -> Option<String> {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn shards_cover_the_samples_once_in_order() {
        for (spp, n) in [(64, 1), (64, 3), (64, 7), (5, 5), (1000, 64)] {
            let mut next = 0;
            for i in 0..n {
                let r = nth(i, n, spp);
                assert_eq!(r.start, next);
                assert!(r.start < r.end);
                next = r.end;
            }
            assert_eq!(next, spp);
        }
    }

    #[test]
    fn flags_and_environments_name_the_range() {
        let none = env_of(&[]);
        assert_eq!(range(None, None, None, 64, &none).unwrap(), None);
        assert_eq!(
            range(Some("8..24"), None, None, 64, &none).unwrap(),
            Some(8..24)
        );
        assert_eq!(
            range(None, Some("2/4"), None, 64, &none).unwrap(),
            Some(32..48)
        );
        let slurm = env_of(&[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert_eq!(
            range(None, Some("auto"), None, 64, &slurm).unwrap(),
            Some(16..32)
        );
        let k8s = env_of(&[("JOB_COMPLETION_INDEX", "3")]);
        assert_eq!(
            range(None, Some("auto"), Some(4), 64, &k8s).unwrap(),
            Some(48..64)
        );
        for (samples, shard, shards, env, needle) in [
            (
                Some("8-24"),
                None,
                None,
                &none as &dyn Fn(&str) -> Option<String>,
                "A..B",
            ),
            (Some("24..8"), None, None, &none, "non-empty range"),
            (Some("0..65"), None, None, &none, "within 0..64"),
            (None, Some("4/4"), None, &none, "numbered 0 to N-1"),
            (None, Some("1/100"), None, &none, "would leave some empty"),
            (None, Some("x/4"), None, &none, "whole numbers"),
            (None, Some("auto"), None, &none, "found neither"),
            (None, Some("auto"), None, &k8s, "needs --shards N"),
            (
                None,
                Some("1/2"),
                Some(2),
                &none,
                "--shards goes with --shard auto",
            ),
        ] {
            let e = range(samples, shard, shards, 64, env)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{samples:?} {shard:?}: {e}");
        }
    }
}
