//! `neumann info`: what this build compiled to and what it runs on.

use std::io::Write;

use anyhow::Result;

/// The CPU's model name, from /proc/cpuinfo where there is one.
pub(super) fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

pub(super) fn run(out: &mut dyn Write) -> Result<i32> {
    let regs = neumann_kernels::registers_per_packet();
    writeln!(out, "neumann {}", env!("CARGO_PKG_VERSION"))?;
    writeln!(out, "SIMD instruction set: {}", neumann_kernels::simd_isa())?;
    writeln!(
        out,
        "lane width: {} f32 lanes per packet ({} {} per operation)",
        neumann_kernels::LANES,
        regs,
        if regs == 1 {
            "256-bit ymm register"
        } else {
            "128-bit xmm registers"
        }
    )?;
    let fused = if neumann_kernels::math::FUSED_MUL_ADD {
        "yes"
    } else {
        "no"
    };
    writeln!(out, "fused multiply-add: {fused}")?;
    writeln!(out, "rayon threads: {}", rayon::current_num_threads())?;
    writeln!(out, "CPU: {}", cpu_model())?;
    Ok(0)
}
