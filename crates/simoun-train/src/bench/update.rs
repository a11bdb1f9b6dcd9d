//! The cost of learning: one encoder training step (the measurement of platform.md) and
//! one full Simoun update (Eq. 2 with every loss on), per CPU backend and convolution,
//! next to the PyTorch reference (`bench/python/simoun_update.py`) run in the same call.

use super::{median, ratio_over_rounds, reference_json};
use crate::allocator::GLIBC_TUNABLES;
use crate::trainer::pixel_tensors;
use anyhow::{Context, Result};
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Distribution, Tensor};
use rand::SeedableRng;
use rand::rngs::StdRng;
use simoun_kernels::conv::{ConvChoice, ConvImplementation, direct_kernels_available};
use simoun_kernels::structure_attention::AttentionPath;
use simoun_nn::{ConvTrunk, ConvTrunkConfig, FeatureHead, FeatureHeadConfig, InteractionKind};
use simoun_replay::{ReplayBuffer, ReplayConfig};
use simoun_sac::{Agent, AgentConfig};
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// Untimed repetitions first: the first two updates still grow the allocator's pools
/// (page faults), so one warm-up is not enough for a steady figure.
const WARM_UP: usize = 2;

/// What `bench update` measures.
#[derive(Debug, Clone)]
pub struct UpdateBenchArgs {
    /// Batch sizes of the full update.
    pub batches: Vec<usize>,
    /// Batch size of the encoder step.
    pub encoder_batch: usize,
    /// Frame height and width.
    pub size: usize,
    /// Timed repetitions after the warm-ups.
    pub repeats: usize,
    /// Whole measurements (every variant and the reference) run one after another; the
    /// table gives the median over rounds and each ratio's spread, so a noisy neighbour
    /// shows as a range instead of passing as a result.
    pub rounds: usize,
    /// Also time burn's own conv on ndarray (about 20 s per encoder step at batch 128).
    pub slow_references: bool,
    /// Time only the default training variant (for profiling).
    pub only_default: bool,
    /// Time only the variants on this backend (`flex`, `ndarray`, or a GPU one built in).
    pub backend: Option<String>,
    /// Where the PyTorch reference runs: `cpu`, or `cuda` next to a GPU backend.
    pub reference_device: String,
    /// Do not run the PyTorch reference.
    pub skip_reference: bool,
    /// The interactive module both sides run (`structural`, the paper's, or `gated-r1`).
    pub interaction: InteractionKind,
    /// Our side's structure attention implementation (`interaction_attention`).
    pub attention: AttentionPath,
    /// The venv's Python, for the PyTorch reference.
    pub python: PathBuf,
    /// The repository root (where `bench/python` lives).
    pub root: PathBuf,
}

/// A backend and the convolution it runs.
#[derive(Debug, Clone, Copy)]
struct Variant {
    name: &'static str,
    backend: &'static str,
    conv: ConvImplementation,
    /// The host conv's direct AVX-512 kernels where the CPU has them (else GEMMs only).
    direct: bool,
}

impl Variant {
    fn device(&self) -> Result<Device> {
        crate::trainer::device(self.backend)
    }

    /// The convolution this variant runs, set in the config as a user sets it.
    fn conv(&self) -> ConvChoice {
        ConvChoice {
            implementation: self.conv,
            direct_kernels: self.direct,
        }
    }
}

/// The measured variants, the default training one first.
fn variants(slow_references: bool) -> Vec<Variant> {
    let mut v = vec![
        Variant {
            name: "flex, host conv (default)",
            backend: "flex",
            conv: ConvImplementation::Auto,
            direct: true,
        },
        Variant {
            name: "flex, burn conv",
            backend: "flex",
            conv: ConvImplementation::Burn,
            direct: true,
        },
        Variant {
            name: "ndarray, host conv",
            backend: "ndarray",
            conv: ConvImplementation::Auto,
            direct: true,
        },
    ];
    // What the direct kernels gain, on CPUs that have them.
    if direct_kernels_available() {
        v.insert(
            1,
            Variant {
                name: "flex, host conv, GEMMs only",
                backend: "flex",
                conv: ConvImplementation::Auto,
                direct: false,
            },
        );
    }
    if slow_references {
        v.push(Variant {
            name: "ndarray, burn conv",
            backend: "ndarray",
            conv: ConvImplementation::Burn,
            direct: true,
        });
    }
    // GPU builds: burn's own ops there (our host ops serve only the CPU backends).
    #[cfg(feature = "wgpu")]
    v.push(Variant {
        name: "wgpu",
        backend: "wgpu",
        conv: ConvImplementation::Auto,
        direct: true,
    });
    #[cfg(feature = "cuda")]
    v.push(Variant {
        name: "cuda",
        backend: "cuda",
        conv: ConvImplementation::Auto,
        direct: true,
    });
    v
}

/// The network of platform.md's measurement: four 3x3 convs of 32 channels on 9 input
/// channels, FC 50, LayerNorm, tanh.
#[derive(Module, Debug)]
struct EncoderStep {
    trunk: ConvTrunk,
    head: FeatureHead,
}

fn time_encoder_step(
    device: &Device,
    batch: usize,
    size: usize,
    repeats: usize,
    conv: ConvChoice,
) -> f64 {
    device.seed(0);
    let trunk = ConvTrunkConfig::new(9).with_conv(conv);
    let (h, w) = trunk.output_size(size, size);
    let mut model = EncoderStep {
        trunk: trunk.init(device),
        head: FeatureHeadConfig::new(32 * h * w).init(device),
    };
    let mut optim = AdamConfig::new().init();
    let x = Tensor::<4>::random(
        [batch, 9, size, size],
        Distribution::Uniform(0.0, 1.0),
        device,
    );
    let mut times = Vec::new();
    for i in 0..WARM_UP + repeats {
        let t = Instant::now();
        let features = model.head.forward(model.trunk.forward(x.clone()));
        let mut grads = features.powi_scalar(2).mean().backward();
        let g = GradientsParams::from_module(&mut grads, &model);
        model = optim.step(1e-3, model, g);
        // Reading one value waits for lazy backends.
        let _ = model
            .head
            .forward(model.trunk.forward(x.clone().narrow(0, 0, 1)))
            .into_data();
        if i >= WARM_UP {
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    median(times)
}

fn time_full_update(
    device: &Device,
    batch: usize,
    size: usize,
    repeats: usize,
    interaction: InteractionKind,
    attention: AttentionPath,
    conv: ConvChoice,
) -> Result<f64> {
    let frame_len = 3 * size * size;
    let mut buffer = ReplayBuffer::<u8>::new(ReplayConfig {
        capacity: 2_000,
        frame_len,
        stack: 3,
        action_dim: 1,
    })?;
    let mut rng = StdRng::seed_from_u64(0);
    let mut frame: Vec<u8> = (0..frame_len).map(|i| (i * 7 % 251) as u8).collect();
    buffer.start_episode(&frame)?;
    for t in 0..1_000 {
        frame.rotate_left(3 + t % 5);
        buffer.push(&[0.5], 0.1, false, &frame)?;
    }
    let mut config = AgentConfig::simoun_dmc(3, size);
    // Every update runs the actor and the momentum targets too, so one update is the full
    // Eq. 2 step (the PyTorch reference does the same).
    config.actor_update_every = 1;
    config.target_update_every = 1;
    if let Some(e) = &mut config.encoder {
        e.interaction = interaction;
        e.conv = conv;
        if interaction == InteractionKind::Structural {
            e.interaction_attention = attention;
        }
    }
    let mut agent = Agent::new(config, 0, 1, device, 0)?;
    let mut times = Vec::new();
    for i in 0..WARM_UP + repeats {
        let sampled = buffer.sample(batch, &mut rng)?;
        let t = Instant::now();
        let tensors = pixel_tensors(&mut agent, &sampled, size, size);
        agent.update(&tensors, 10_000 + i as u64)?;
        if i >= WARM_UP {
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(median(times))
}

/// The PyTorch reference's median times (ms) for each part, or why it could not run;
/// with `our_malloc`, under the allocator settings our binary uses.
fn pytorch(args: &UpdateBenchArgs, our_malloc: bool) -> Result<serde_json::Value, String> {
    let script = args.root.join("bench/python/simoun_update.py");
    let batches: Vec<String> = args.batches.iter().map(|b| b.to_string()).collect();
    let mut command = Command::new(&args.python);
    if our_malloc {
        command.env("GLIBC_TUNABLES", GLIBC_TUNABLES);
    } else {
        command.env_remove("GLIBC_TUNABLES");
    }
    command
        .arg(&script)
        .args(["--size", &args.size.to_string()])
        .args(["--repeats", &args.repeats.to_string()])
        .args(["--encoder-batch", &args.encoder_batch.to_string()])
        .args(["--device", &args.reference_device])
        .args(["--interaction", interaction_name(args.interaction)])
        .arg("--batches")
        .args(&batches);
    reference_json(&mut command, &args.python, &script)
}

/// The module's name as the config and the reference spell it.
fn interaction_name(kind: InteractionKind) -> &'static str {
    match kind {
        InteractionKind::Structural => "structural",
        InteractionKind::GatedR1 => "gated-r1",
        InteractionKind::CrossAttention => "cross-attention",
        InteractionKind::None => "none",
    }
}

/// One row of the table: a part and the variant that runs it.
struct Row {
    label: String,
    key: String,
    variant: Variant,
}

/// The figures of one round.
struct Round {
    /// Ours, row by row (ms).
    ours: Vec<f64>,
    /// The reference as shipped and with our allocator settings.
    reference: Result<serde_json::Value, String>,
    tuned: Result<serde_json::Value, String>,
}

fn reference_ms(r: &Result<serde_json::Value, String>, key: &str) -> Option<f64> {
    r.as_ref()
        .ok()
        .and_then(|v| v.get(key))
        .and_then(|v| v.as_f64())
}

/// Every row and the reference once.
fn measure_round(args: &UpdateBenchArgs, rows: &[Row]) -> Result<Round> {
    let (reference, tuned) = if args.skip_reference {
        let why = Err("skipped (--skip-reference true)".to_string());
        (why.clone(), why)
    } else {
        (pytorch(args, false), pytorch(args, true))
    };
    let mut ours = Vec::with_capacity(rows.len());
    for row in rows {
        let device = row.variant.device()?;
        ours.push(if row.key == "encoder" {
            time_encoder_step(
                &device,
                args.encoder_batch,
                args.size,
                args.repeats,
                row.variant.conv(),
            )
        } else {
            let batch = row
                .key
                .trim_start_matches("update_b")
                .parse()
                .context("batch")?;
            time_full_update(
                &device,
                batch,
                args.size,
                args.repeats,
                args.interaction,
                args.attention,
                row.variant.conv(),
            )?
        });
    }
    Ok(Round {
        ours,
        reference,
        tuned,
    })
}

/// The rows to time, parts in table order, the default variant first in each.
fn rows(args: &UpdateBenchArgs) -> Vec<Row> {
    let mut parts: Vec<(String, String)> = vec![(
        format!("encoder step b{}", args.encoder_batch),
        "encoder".to_string(),
    )];
    for b in &args.batches {
        parts.push((format!("full update b{b}"), format!("update_b{b}")));
    }
    let mut all = variants(args.slow_references);
    if let Some(backend) = &args.backend {
        all.retain(|v| v.backend == backend);
    }
    if args.only_default {
        all.truncate(1);
    }
    parts
        .into_iter()
        .flat_map(|(label, key)| {
            all.iter().map(move |&variant| Row {
                label: label.clone(),
                key: key.clone(),
                variant,
            })
        })
        .collect()
}

/// Runs every measurement `rounds` times and prints the table with ratios to PyTorch.
pub fn bench_update(args: &UpdateBenchArgs) -> Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let rounds = args.rounds.max(1);
    println!(
        "bench update: {s}x{s} frames, k = 3, Simoun with every loss, interaction {}{} | {cores} cores | median of {} after {WARM_UP} warm-ups{}",
        interaction_name(args.interaction),
        match args.attention {
            AttentionPath::Auto => "",
            AttentionPath::OneMap => " (attention one-map)",
            AttentionPath::Composed => " (attention composed)",
        },
        args.repeats,
        if rounds > 1 {
            format!(", {rounds} rounds: median over rounds (ratio range)")
        } else {
            String::new()
        },
        s = args.size
    );
    let kept = crate::allocator::keep_freed_memory();
    println!(
        "  allocator: {}",
        if kept {
            "freed memory kept in the heap (glibc mallopt, as `simoun` always runs)"
        } else {
            "system defaults (not glibc)"
        }
    );
    let rows = rows(args);
    let measured = (0..rounds)
        .map(|_| measure_round(args, &rows))
        .collect::<Result<Vec<_>>>()?;
    let width = if rounds > 1 { 18 } else { 10 };
    println!(
        "  {:<22} {:<34} {:>9} {:>width$} {:>width$}",
        "part", "backend", "ms", "/ PyTorch", "/ PyTorch, our malloc"
    );
    for (i, row) in rows.iter().enumerate() {
        let pairs = |tuned: bool| -> Vec<(f64, Option<f64>)> {
            measured
                .iter()
                .map(|r| {
                    let reference = if tuned { &r.tuned } else { &r.reference };
                    (r.ours[i], reference_ms(reference, &row.key))
                })
                .collect()
        };
        let ms = median(measured.iter().map(|r| r.ours[i]).collect());
        println!(
            "  {:<22} {:<34} {ms:>9.1} {:>width$} {:>width$}",
            row.label,
            row.variant.name,
            ratio_over_rounds(&pairs(false)),
            ratio_over_rounds(&pairs(true)),
        );
        let last_of_part = rows.get(i + 1).is_none_or(|next| next.key != row.key);
        if last_of_part {
            for (name, tuned) in [
                ("PyTorch (reference, defaults)", false),
                ("PyTorch (reference, our malloc)", true),
            ] {
                let times: Option<Vec<f64>> = measured
                    .iter()
                    .map(|r| reference_ms(if tuned { &r.tuned } else { &r.reference }, &row.key))
                    .collect();
                let ms = times.map_or("-".to_string(), |t| format!("{:.1}", median(t)));
                println!("  {:<22} {name:<34} {ms:>9}", row.label);
            }
        }
    }
    // The limit lines time the default training variant's parts (flex, host ops).
    if args.backend.as_deref().is_none_or(|b| b == "flex") {
        let default = variants(false)[0];
        let batch = args
            .batches
            .iter()
            .copied()
            .max()
            .unwrap_or(args.encoder_batch);
        super::limit::print_limits(
            &default.device()?,
            default.conv(),
            batch,
            args.size,
            args.repeats,
            cores,
        );
    }
    let first = &measured[0];
    match (&first.reference, &first.tuned) {
        (Err(why), _) | (_, Err(why)) => println!("  PyTorch reference not measured: {why}"),
        (Ok(v), _) => println!(
            "  PyTorch {}, {} threads; \"our malloc\": GLIBC_TUNABLES={GLIBC_TUNABLES}",
            v.get("torch").map_or("?".to_string(), |t| t.to_string()),
            reference_ms(&first.reference, "threads").unwrap_or(0.0)
        ),
    }
    Ok(())
}
