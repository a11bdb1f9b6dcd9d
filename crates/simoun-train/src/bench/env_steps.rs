//! Pixel environment steps per second: ours against the same environment stepped from
//! plain Python (dm_control for the DMControl tasks, highway-env for `driving`, Meta-World
//! for the drawer tasks), same action repeat, frames and work per step, in one run.

use super::median;
use anyhow::{Context, Result, bail};
use simoun_envs::Env;
use simoun_envs::dmc::{DmcConfig, DmcEnv, task_info};
use simoun_envs::gym::driving::DRIVING;
use simoun_envs::gym::{
    AtariConfig, AtariEnv, AtariRole, DrawerConfig, DrawerEnv, DrawerRender, DrivingConfig,
    DrivingEnv, is_atari_task, is_drawer_task,
};
use simoun_envs::wrappers::ActionRepeat;
use simoun_envs::wrappers::FrameStack;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// What `bench env` measures.
#[derive(Debug, Clone)]
pub struct EnvBenchArgs {
    /// Task name.
    pub task: String,
    /// Action repeat (`None`: the paper's value for the task).
    pub action_repeat: Option<usize>,
    /// Agent steps per repetition.
    pub steps: usize,
    /// Timed repetitions after one warm-up.
    pub repeats: usize,
    /// The project venv's python, which runs the dm_control side.
    pub python: PathBuf,
    /// The repository root (for the reference script).
    pub root: PathBuf,
}

/// Runs both sides and prints steps/s and the ratio ours / dm_control.
pub fn bench_env(args: &EnvBenchArgs) -> Result<()> {
    if args.task == DRIVING {
        return bench_driving(args);
    }
    if is_drawer_task(&args.task) {
        return bench_drawer(args);
    }
    if is_atari_task(&args.task) {
        return bench_atari(args);
    }
    let info = task_info(&args.task)?;
    let repeat = args.action_repeat.unwrap_or(info.default_action_repeat);
    let config = DmcConfig::pixels(&args.task);
    let ours = ours_steps_per_s(&config, repeat, args.steps, args.repeats)?;
    let theirs = dm_control_steps_per_s(args, &config, repeat)?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "bench env: {} | action repeat {repeat} | render {r}x{r} -> {f}x{f} | quality dmc | {cores} cores | median of {}",
        args.task,
        args.repeats,
        r = config.render_size,
        f = config.frame_size,
    );
    print_versus(
        "dm_control (Python)",
        "ratio simoun/dm_control",
        ours,
        theirs,
    );
    compositing_cost(&config, args.steps, args.repeats)?;
    flow_cost(args, &config, repeat)
}

/// The optical flow of the Sec. 3.8 encoders, computed once per stored frame: ours
/// (Farneback, `simoun_envs::optical_flow`) against OpenCV's `calcOpticalFlowFarneback` on
/// the same frames (one thread each, the same parameters), in ms per frame, beside a
/// plain render.
fn flow_cost(args: &EnvBenchArgs, config: &DmcConfig, repeat: usize) -> Result<()> {
    use simoun_envs::optical_flow::{FarnebackParams, GreyImage, farneback};
    let mut env = ActionRepeat::new(DmcEnv::new(config)?, repeat)?;
    let dim = env.spec().action.dim;
    env.reset(Some(0))?;
    let count = args.steps.clamp(2, 64);
    let mut frames = Vec::with_capacity(count);
    for t in 0..count {
        let action: Vec<f32> = (0..dim)
            .map(|i| ((t * 7 + i * 3) as f32 * 0.37).sin())
            .collect();
        env.step(&action)?;
        let p = env.render()?;
        frames.push(GreyImage::grey_bytes_of_rgb(p.latest(), p.width, p.height));
    }
    let side = config.frame_size;
    let images: Vec<GreyImage> = frames
        .iter()
        .map(|f| GreyImage::from_bytes(f, side, side))
        .collect();
    let params = FarnebackParams::default();
    let mut pair = 0;
    let ours_ms = ms_per_call(count - 1, args.repeats, || {
        let i = pair % (count - 1);
        pair += 1;
        std::hint::black_box(farneback(&images[i], &images[i + 1], &params));
        Ok(())
    })?;
    let file = std::env::temp_dir().join(format!("simoun-bench-flow-{}.u8", std::process::id()));
    std::fs::write(&file, frames.concat())?;
    let out = Command::new(&args.python)
        .arg(args.root.join("tests/python/farneback_reference.py"))
        .arg("--time")
        .arg(&file)
        .args([count, side, side, args.repeats].map(|v| v.to_string()))
        .output()
        .context("running the OpenCV reference")?;
    let _ = std::fs::remove_file(&file);
    if !out.status.success() {
        bail!(
            "farneback_reference.py failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let theirs_ms: f64 = String::from_utf8_lossy(&out.stdout)
        .trim()
        .parse()
        .context("reading the OpenCV reference's time")?;
    println!(
        "  optical flow per stored frame ({side}x{side} grey, Farneback 0.5/3/15/3/5/1.2, one thread), ms:"
    );
    println!("  {:<22} {:>12.3}", "ours (Rust)", ours_ms);
    println!("  {:<22} {:>12.3}", "OpenCV (Python)", theirs_ms);
    println!(
        "  {:<22} {:>12.2}x",
        "ratio ours/OpenCV",
        ours_ms / theirs_ms
    );
    Ok(())
}

/// DMControl-GB's video-hard frame (green-screen render, then the clip composited)
/// against a plain render, in ms per frame, and the compositing alone.
fn compositing_cost(config: &DmcConfig, frames: usize, repeats: usize) -> Result<()> {
    use simoun_envs::dmc::SceneColors;
    use simoun_envs::video::{default_standin_dir, ensure_standin_set};
    use simoun_envs::wrappers::{HsvKey, VideoBackground, clip_paths, composite};
    let dir = default_standin_dir().context("no workspace for the stand-in clips")?;
    ensure_standin_set(&dir)?;
    let mut plain = DmcEnv::new(config)?;
    plain.reset(Some(0))?;
    let plain_ms = ms_per_call(frames, repeats, || plain.render().map(drop))?;
    let mut green = DmcEnv::new(&DmcConfig {
        colors: SceneColors::GreenScreen { floor: true },
        ..config.clone()
    })?;
    green.reset(Some(0))?;
    // The compositing alone, on a copy of one green-screen frame each time (so every time
    // keys the same pixels) and one background.
    let keyed = green.render()?;
    let background = vec![7u8; keyed.height * keyed.width * 3];
    let composite_ms = ms_per_call(frames, repeats, || {
        let mut frame = keyed.clone();
        composite(&mut frame, &background, &HsvKey::DMCGB);
        Ok(())
    })?;
    let clips = clip_paths(&dir.join("video_hard"), 100)?;
    let mut video = VideoBackground::new(green, clips, 0)?;
    video.reset(Some(0))?;
    let video_ms = ms_per_call(frames, repeats, || video.render().map(drop))?;
    println!(
        "  video-hard frames ({f}x{f}, stand-in clips), ms per frame:",
        f = config.frame_size
    );
    println!("  {:<22} {:>12.3}", "plain render", plain_ms);
    println!("  {:<22} {:>12.3}", "video-hard render", video_ms);
    println!("  {:<22} {:>12.3}", "  of which compositing", composite_ms);
    println!(
        "  {:<22} {:>12.2}x",
        "ratio video-hard/plain",
        video_ms / plain_ms
    );
    Ok(())
}

/// Milliseconds per call of `f`, the median over `repeats` timed runs of `calls` calls
/// after one untimed run.
fn ms_per_call(
    calls: usize,
    repeats: usize,
    mut f: impl FnMut() -> Result<(), simoun_envs::EnvError>,
) -> Result<f64> {
    let mut times = Vec::new();
    for _ in 0..=repeats {
        let start = Instant::now();
        for _ in 0..calls {
            f()?;
        }
        times.push(start.elapsed().as_secs_f64() * 1e3 / calls as f64);
    }
    Ok(median(times[1..].to_vec()))
}

/// The driving task: ours (Rust driving highway-env through the bridge, Eq. 1 in Rust)
/// against the same env, config and per-step work in plain Python.
fn bench_driving(args: &EnvBenchArgs) -> Result<()> {
    let config = DrivingConfig::default();
    let repeat = args.action_repeat.unwrap_or(4);
    let env = ActionRepeat::new(DrivingEnv::new(config.clone())?, repeat)?;
    let ours = steps_per_s(env, args.steps, args.repeats)?;
    let script = args.root.join("bench/python/driving_env_steps.py");
    let kwargs = config.gym_config().kwargs.to_string();
    let theirs = python_steps_per_s(
        args,
        &script,
        &[
            kwargs,
            repeat.to_string(),
            args.steps.to_string(),
            args.repeats.to_string(),
            config.dt().to_string(),
        ],
    )?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "bench env: driving ({}, {} vehicles) | action repeat {repeat} | {}x{} RGB | {cores} cores | median of {}",
        config.env_id, config.vehicles, config.height, config.width, args.repeats
    );
    print_versus("highway-env (Python)", "ratio simoun/Python", ours, theirs);
    Ok(())
}

/// A DrawerWorld task: ours (Rust stepping Meta-World through the bridge) against the same
/// env, texture and camera stepped from plain Python, in both render qualities.
fn bench_drawer(args: &EnvBenchArgs) -> Result<()> {
    let repeat = args.action_repeat.unwrap_or(2);
    let script = args.root.join("bench/python/drawer_env_steps.py");
    let mut rows = Vec::new();
    for render in [DrawerRender::Metaworld, DrawerRender::Fast] {
        let config = DrawerConfig {
            render,
            ..DrawerConfig::default()
        };
        let env = ActionRepeat::new(DrawerEnv::new(&args.task, &config)?, repeat)?;
        let ours = steps_per_s(env, args.steps, args.repeats)?;
        let kwargs = config.gym_config(&args.task).kwargs.to_string();
        let theirs = python_steps_per_s(
            args,
            &script,
            &[
                kwargs,
                repeat.to_string(),
                args.steps.to_string(),
                args.repeats.to_string(),
            ],
        )?;
        rows.push((render, ours, theirs));
    }
    let config = DrawerConfig::default();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "bench env: {} (Meta-World, {} table, {} camera) | action repeat {repeat} | {}x{} RGB | {cores} cores | median of {}",
        args.task,
        config.texture.name(),
        config.camera,
        config.height,
        config.width,
        args.repeats
    );
    println!(
        "  {:<12} {:>22} {:>22} {:>8}",
        "render", "simoun (Rust) steps/s", "Meta-World (Python)", "ratio"
    );
    for (render, ours, theirs) in rows {
        println!(
            "  {:<12} {:>22.1} {:>22.1} {:>7.2}x",
            render.name(),
            ours,
            theirs,
            ours / theirs
        );
    }
    Ok(())
}

/// An Atari game: ours (Rust stepping ALE through the bridge, a stack of 4 frames) against
/// the same env and stack in plain Python.
fn bench_atari(args: &EnvBenchArgs) -> Result<()> {
    let config = AtariConfig::default();
    let env = AtariEnv::new(&args.task, &config, AtariRole::Training)?;
    let ours = steps_per_s(FrameStack::new(env, 4)?, args.steps, args.repeats)?;
    let script = args.root.join("bench/python/atari_env_steps.py");
    let kwargs = config.gym_config(&args.task)?.kwargs.to_string();
    let theirs = python_steps_per_s(
        args,
        &script,
        &[kwargs, args.steps.to_string(), args.repeats.to_string()],
    )?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "bench env: {} (ALE, frame skip {}, {}x{} grey, stack 4) | {cores} cores | median of {}",
        args.task, config.frame_skip, config.screen_size, config.screen_size, args.repeats
    );
    print_versus("ale-py (Python)", "ratio simoun/Python", ours, theirs);
    Ok(())
}

/// The agent steps/s table of one env: ours, the Python reference (`reference`), their
/// ratio (`ratio`).
fn print_versus(reference: &str, ratio: &str, ours: f64, theirs: f64) {
    println!("  {:<22} {:>12}", "", "agent steps/s");
    println!("  {:<22} {:>12.1}", "simoun (Rust)", ours);
    println!("  {:<22} {:>12.1}", reference, theirs);
    println!("  {:<22} {:>12.2}x", ratio, ours / theirs);
}

fn ours_steps_per_s(
    config: &DmcConfig,
    repeat: usize,
    steps: usize,
    repeats: usize,
) -> Result<f64> {
    steps_per_s(
        ActionRepeat::new(DmcEnv::new(config)?, repeat)?,
        steps,
        repeats,
    )
}

/// Agent steps per second of `env` under uniformly random actions (random choices, one-hot,
/// when discrete).
fn steps_per_s(mut env: impl Env, steps: usize, repeats: usize) -> Result<f64> {
    let spec = env.spec().action.clone();
    let dim = spec.dim;
    let mut rng_state = 0x2545_f491_4f6c_dd1du64;
    let mut action = vec![0.0f32; dim];
    let mut rates = Vec::new();
    env.reset(Some(0))?;
    for _ in 0..=repeats {
        let start = Instant::now();
        for _ in 0..steps {
            for a in &mut action {
                rng_state ^= rng_state << 13;
                rng_state ^= rng_state >> 7;
                rng_state ^= rng_state << 17;
                *a = (rng_state >> 40) as f32 / (1u64 << 23) as f32 - 1.0;
            }
            let step = if spec.is_discrete() {
                let choice = (0..dim)
                    .max_by(|&i, &j| action[i].total_cmp(&action[j]))
                    .unwrap_or(0);
                env.step(&spec.one_hot(choice))?
            } else {
                env.step(&action)?
            };
            if step.done() {
                env.reset(None)?;
            }
        }
        rates.push(steps as f64 / start.elapsed().as_secs_f64());
    }
    Ok(median(rates[1..].to_vec()))
}

fn dm_control_steps_per_s(args: &EnvBenchArgs, config: &DmcConfig, repeat: usize) -> Result<f64> {
    let script = args.root.join("bench/python/dmc_env_steps.py");
    python_steps_per_s(
        args,
        &script,
        &[
            args.task.clone(),
            repeat.to_string(),
            config.render_size.to_string(),
            config.frame_size.to_string(),
            args.steps.to_string(),
            args.repeats.to_string(),
        ],
    )
}

/// Runs a reference script and reads its `{"steps_per_s": [...]}` line.
fn python_steps_per_s(
    args: &EnvBenchArgs,
    script: &std::path::Path,
    argv: &[String],
) -> Result<f64> {
    let out = Command::new(&args.python)
        .arg(script)
        .args(argv)
        .env("MUJOCO_GL", "egl")
        .output()
        .with_context(|| format!("running {}", args.python.display()))?;
    if !out.status.success() {
        bail!(
            "{} failed:\n{}",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    #[derive(serde::Deserialize)]
    struct Reply {
        steps_per_s: Vec<f64>,
    }
    let stdout = String::from_utf8(out.stdout)?;
    let line = stdout
        .lines()
        .last()
        .context("the reference benchmark printed nothing")?;
    let reply: Reply =
        serde_json::from_str(line).context("parsing the reference benchmark's output")?;
    Ok(median(reply.steps_per_s))
}
