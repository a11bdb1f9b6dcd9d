//! `simoun bench attention`: the memory of one tracked structure attention (Eq. 4-5) per
//! path, side by side: what the autodiff graph retains between the forward and the
//! backward, and the peak over both. Each path runs in a process of its own, so that one
//! path's freed memory does not serve the next; the resident set (`/proc/self/status`) is
//! the measure, which on a CPU backend and on a software GPU adapter (lavapipe) holds the
//! tensors themselves.

use anyhow::{Context, Result, bail};
use burn::tensor::{Distribution, Tensor};
use simoun_kernels::structure_attention::{
    AttentionPath, OuterNorm, SoftmaxAxis, structure_attention, structure_attention_composed,
    structure_attention_one_map,
};
use std::process::Command;

/// What the attention bench measures.
#[derive(Debug, Clone)]
pub struct AttentionBenchArgs {
    /// Backend name (`flex`, `ndarray`, `wgpu`, `cuda`).
    pub backend: String,
    /// Batch size.
    pub batch: usize,
    /// Query and key positions per map (1225: DMControl's 35x35 maps).
    pub positions: usize,
    /// Key frames (2: Eq. 4's `t-2` and `t`).
    pub key_frames: usize,
    /// Query/key and value channels (32: the trunk's).
    pub channels: usize,
    /// Measure only this path, in this process (set by the parent for its children).
    pub only: Option<String>,
    /// Instead of the attention alone, one whole Simoun update (Table A2's agent, every
    /// loss, the actor and the targets stepped) at this frame size, batch `batch`, with
    /// each attention path.
    pub update_size: Option<usize>,
}

/// The paths a backend has: the op `structure_attention` dispatches to (the host op on
/// the CPU backends, the fused kernels on the GPU ones), the one-map device op, and burn's
/// composition.
fn paths(backend: &str, update: bool) -> Vec<&'static str> {
    match (backend, update) {
        ("flex" | "ndarray", true) => vec!["auto", "composed"],
        ("flex" | "ndarray", false) => vec!["host", "one-map", "composed"],
        (_, true) => vec!["auto", "one-map", "composed"],
        (_, false) => vec!["fused", "one-map", "composed"],
    }
}

/// Runs each path in a child process and prints the table, or, with `only`, measures one
/// path here and prints its JSON line.
pub fn bench_attention(args: &AttentionBenchArgs) -> Result<()> {
    if let Some(path) = &args.only {
        let (baseline, retained, peak) = match args.update_size {
            Some(size) => measure_update(args, path, size)?,
            None => measure(args, path)?,
        };
        println!(
            "{{\"path\":\"{path}\",\"baseline_mb\":{baseline:.1},\"retained_mb\":{retained:.1},\"peak_mb\":{peak:.1}}}"
        );
        return Ok(());
    }
    let positions = match args.update_size {
        // The trunk's map: (size - 3) / 2 + 1 - 6 per side.
        Some(size) => ((size - 3) / 2 - 5).pow(2),
        None => args.positions,
    };
    let map_mb = (args.batch * positions * positions * 4) as f64 / 1e6;
    match args.update_size {
        Some(size) => println!(
            "one Simoun update on {} (Table A2's agent, every loss, actor and targets stepped): \
             batch {}, {size}x{size} frames, N = M = {positions}; one [B, N, M] map is \
             {map_mb:.0} MB",
            args.backend, args.batch
        ),
        None => println!(
            "structure attention, one tracked forward and backward on {}: batch {}, N = M = {}, \
             {} key frames, {} channels; one [B, N, M] map is {map_mb:.0} MB",
            args.backend, args.batch, args.positions, args.key_frames, args.channels
        ),
    }
    println!(
        "  {:<10} {:>14} {:>10} {:>12} {:>10}",
        "path", "retained (MB)", "in maps", "peak (MB)", "in maps"
    );
    let exe = std::env::current_exe().context("locating the simoun binary")?;
    let mut rows = Vec::new();
    for path in paths(&args.backend, args.update_size.is_some()) {
        let mut command = Command::new(&exe);
        command.args(["bench", "attention", "--backend", &args.backend]);
        if let Some(size) = args.update_size {
            command.args(["--update-size", &size.to_string()]);
        }
        let out = command
            .args(["--batch", &args.batch.to_string()])
            .args(["--positions", &args.positions.to_string()])
            .args(["--key-frames", &args.key_frames.to_string()])
            .args(["--channels", &args.channels.to_string()])
            .args(["--only", path])
            .output()
            .with_context(|| format!("running {}", exe.display()))?;
        if !out.status.success() {
            bail!(
                "the {path} path failed: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let line = text
            .lines()
            .rev()
            .find(|l| l.starts_with('{'))
            .with_context(|| format!("the {path} path printed no measurement: {text}"))?;
        let v: serde_json::Value = serde_json::from_str(line)?;
        let read = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        let (retained, peak) = (read("retained_mb"), read("peak_mb"));
        println!(
            "  {path:<10} {retained:>14.0} {:>10.1} {peak:>12.0} {:>10.1}",
            retained / map_mb,
            peak / map_mb
        );
        rows.push((path, retained, peak));
    }
    let ours = match (args.update_size, rows.first()) {
        (Some(_), _) => "auto",
        (None, Some(first)) => first.0,
        (None, None) => "one-map",
    };
    if let (Some(one), Some(composed)) = (
        rows.iter().find(|r| r.0 == ours),
        rows.iter().find(|r| r.0 == "composed"),
    ) {
        println!(
            "  ratio {ours}/composed: retained {:.2}x, peak {:.2}x",
            one.1 / composed.1,
            one.2 / composed.2
        );
    }
    Ok(())
}

/// `(baseline, retained, peak)` in MB: the resident set once the inputs exist, its growth
/// over the tracked forward (the graph alive), and the high-water mark's growth over the
/// forward and backward.
fn measure(args: &AttentionBenchArgs, path: &str) -> Result<(f64, f64, f64)> {
    let device = crate::trainer::device(&args.backend)?.autodiff();
    device.seed(3);
    let (b, n, k, c) = (args.batch, args.positions, args.key_frames, args.channels);
    let normal = Distribution::Normal(0.0, 1.0);
    let q = Tensor::<3>::random([b, c, n], normal, &device).require_grad();
    let keys = Tensor::<4>::random([b, k, c, n], normal, &device).require_grad();
    let v = Tensor::<3>::random([b, c, n], normal, &device).require_grad();
    let r = Tensor::<3>::random([b, c, n], normal, &device);
    // Reading a value waits for the device's queue, so the set holds what is computed.
    let sync = |t: Tensor<3>| t.sum().into_scalar::<f32>();
    sync(q.clone() + v.clone() + keys.clone().sum_dim(1).reshape([b, c, n]));
    let baseline = resident_mb("VmRSS")?;
    let scale = 1.0 / (c as f64).sqrt();
    let (q2, k2, v2) = (q.clone(), keys.clone(), v.clone());
    let out = match path {
        // What `structure_attention` runs on the backend: the host op or the fused kernels.
        "host" | "fused" => {
            structure_attention(q2, k2, v2, scale, OuterNorm::Softmax, SoftmaxAxis::Keys)
        }
        "one-map" => structure_attention_one_map(q2, k2, v2, scale, OuterNorm::Softmax),
        "composed" => {
            structure_attention_composed(q2, k2, v2, scale, OuterNorm::Softmax, SoftmaxAxis::Keys)
        }
        other => bail!("--only: unknown path `{other}` (host, fused, one-map, composed)"),
    };
    sync(out.clone());
    let retained = resident_mb("VmRSS")? - baseline;
    let grads = (out * r).sum().backward();
    let dq = q.grad(&grads).context("the queries' gradient")?;
    sync(dq);
    let peak = resident_mb("VmHWM")? - baseline;
    Ok((baseline, retained, peak))
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
unsafe extern "C" {
    /// glibc's `malloc_trim`: returns the heap's free pages to the system.
    fn malloc_trim(pad: usize) -> i32;
}

/// `(baseline, retained, peak)` in MB of one Simoun update with the attention `path`
/// (`auto`, `one-map`, `composed`): the resident set once the agent and its batch exist, its growth
/// over the update (what the update leaves: optimizer moments on their first step), and
/// the high-water mark's growth.
fn measure_update(args: &AttentionBenchArgs, path: &str, size: usize) -> Result<(f64, f64, f64)> {
    let attention = match path {
        "auto" => AttentionPath::Auto,
        "one-map" => AttentionPath::OneMap,
        "composed" => AttentionPath::Composed,
        other => {
            bail!("--only: unknown path `{other}` with --update-size (auto, one-map, composed)")
        }
    };
    let device = crate::trainer::device(&args.backend)?.autodiff();
    let mut config = simoun_sac::AgentConfig::simoun_dmc(3, size);
    config.actor_update_every = 1;
    config.target_update_every = 1;
    if let Some(e) = &mut config.encoder {
        e.interaction_attention = attention;
    }
    let mut agent = simoun_sac::Agent::new(config, 0, 1, &device, 0)?;
    let (b, k, frame) = (args.batch, 3, 3 * size * size);
    // Each sample's k + 1 frames, the next stack shifted by one, as the replay's.
    let frames: Vec<u8> = (0..b * (k + 1) * frame)
        .map(|i| ((i * 7919) % 251) as u8)
        .collect();
    let stacks = |offset: usize| -> Vec<u8> {
        let per = (k + 1) * frame;
        (0..b)
            .flat_map(|s| frames[s * per + offset * frame..s * per + (offset + k) * frame].to_vec())
            .collect()
    };
    let batch = simoun_replay::Batch {
        size: b,
        stack: k,
        frame_len: frame,
        obs: stacks(0),
        action: (0..b).map(|i| (i % 5) as f32 * 0.4 - 0.8).collect(),
        reward: (0..b).map(|i| (i % 3) as f32 * 0.5).collect(),
        next_obs: stacks(1),
        not_done: vec![1.0; b],
    };
    let baseline = resident_mb("VmRSS")?;
    let tensors = agent.pixel_batch(&batch, [size, size]);
    agent.update(&tensors, 10_000)?;
    agent.take_logged_means();
    let retained = resident_mb("VmRSS")? - baseline;
    let peak = resident_mb("VmHWM")? - baseline;
    Ok((baseline, retained, peak))
}

/// A `/proc/self/status` field (`VmRSS`, `VmHWM`) in MB, after the allocator has returned
/// its free pages (so that the resident set counts live tensors, not freed ones).
fn resident_mb(field: &str) -> Result<f64> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only releases free memory and takes no pointer.
    unsafe {
        malloc_trim(0);
    }
    let status =
        std::fs::read_to_string("/proc/self/status").context("reading /proc/self/status")?;
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .with_context(|| format!("no {field} in /proc/self/status (Linux only)"))?;
    Ok(kb * 1024.0 / 1e6)
}
