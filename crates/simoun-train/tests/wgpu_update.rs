//! The GPU path on a Vulkan device (Mesa's lavapipe on a machine without a GPU): with the
//! same weights, Simoun on wgpu (burn's composed ops, the structure attention of Eq. 4-5
//! among them) gives flex's (our host ops) policy and first losses, its updates stay
//! finite, and each update reads from the device as often as docs/gpu.md says; and a run
//! checkpointed on flex resumes and trains on wgpu.
//!
//! Built with the `wgpu` feature only:
//! `cargo test --release --workspace --features simoun-train/wgpu --test wgpu_update`.

#[cfg(feature = "wgpu")]
mod common;

#[cfg(not(feature = "wgpu"))]
#[test]
#[ignore = "needs the wgpu feature and a Vulkan driver (mesa-vulkan-drivers will do): \
            cargo test --release --workspace --features simoun-train/wgpu --test wgpu_update"]
fn simoun_on_wgpu_matches_flex() {}

#[cfg(feature = "wgpu")]
#[test]
fn simoun_on_wgpu_matches_flex() {
    use burn::tensor::{Device, DeviceKind};
    use simoun_sac::{Agent, AgentConfig, device_reads};

    const SIZE: usize = 40;
    let (b, k) = (4, 3);
    let frame = 3 * SIZE * SIZE;
    let mut config = AgentConfig::simoun_dmc(k, SIZE);
    config.hidden_dim = 32;
    config.aux_hidden_dim = 32;
    // Both agents start from the flex agent's weights (the backends' generators differ).
    let flex_device = Device::flex().autodiff();
    let mut flex = Agent::new(config.clone(), 0, 2, &flex_device, 3).unwrap();
    let mut wgpu = Agent::new(
        config,
        0,
        2,
        &Device::wgpu(DeviceKind::DefaultDevice).autodiff(),
        3,
    )
    .unwrap();
    wgpu.restore(&flex.snapshot().unwrap()).unwrap();

    // Stacks of `k + 1` frames per sample, the next stack shifted by one, as the replay's.
    let frames: Vec<u8> = (0..b * (k + 1) * frame)
        .map(|i| ((i * 7919) % 251) as u8)
        .collect();
    let stacks = |offset: usize| -> Vec<u8> {
        let per = (k + 1) * frame;
        (0..b)
            .flat_map(|s| frames[s * per + offset * frame..s * per + (offset + k) * frame].to_vec())
            .collect()
    };
    let replay_batch = simoun_replay::Batch {
        size: b,
        stack: k,
        frame_len: frame,
        obs: stacks(0),
        action: vec![0.3, -0.5, 0.9, 0.1, -0.2, 0.4, 0.0, -1.0],
        reward: vec![0.0, 0.5, 1.0, 0.25],
        next_obs: stacks(1),
        not_done: vec![1.0; b],
    };
    // The two backends sum in different orders (burn's composed kernels on wgpu, our host
    // ops on flex): f32 reductions over a few thousand terms stay within about 1e-5 of
    // each other relatively, so 1e-4 leaves room and still catches a wrong term (measured
    // on lavapipe: 2e-7 for the actions, 1e-7 to 8e-7 for the losses).
    let close = |what: &str, a: f32, w: f32| {
        let tolerance = 1e-4 * a.abs().max(w.abs()).max(1.0);
        eprintln!(
            "{what}: flex {a} wgpu {w} (|difference| {:.2e})",
            (a - w).abs()
        );
        assert!((a - w).abs() <= tolerance, "{what}: flex {a} vs wgpu {w}");
    };

    let obs = stacks(0)[..k * frame].to_vec();
    let act = |agent: &Agent| agent.act(agent.obs_tensor_pixels(&obs, [1, k, 3, SIZE, SIZE]), true);
    for (i, (a, w)) in act(&flex).into_iter().zip(act(&wgpu)).enumerate() {
        close(&format!("action[{i}] of the same weights"), a, w);
    }

    // The first update: the terms that read no sampled action (L_tran, L_con, L_re and the
    // bonus) on the same weights and the same augmentation draws. The critic's and actor's
    // losses, and so the updated weights, read the policy's reparameterisation noise, which
    // each backend draws from its own generator: those are checked for finiteness only.
    let flex_batch = flex.pixel_batch(&replay_batch, [SIZE, SIZE]);
    let wgpu_batch = wgpu.pixel_batch(&replay_batch, [SIZE, SIZE]);
    let f = flex.update(&flex_batch, 1000).unwrap();
    let before = device_reads();
    let w = wgpu.update(&wgpu_batch, 1000).unwrap();
    let first_reads = device_reads() - before;
    for (name, a, x) in [
        ("L_tran", f.transition_loss, w.transition_loss),
        ("L_con", f.contrastive_loss, w.contrastive_loss),
        ("L_re", f.reward_loss, w.reward_loss),
    ] {
        close(name, a.unwrap(), x.unwrap());
    }
    let (fl, wl) = (flex.take_logged_means(), wgpu.take_logged_means());
    close(
        "intrinsic bonus",
        fl.intrinsic_reward.unwrap(),
        wl.intrinsic_reward.unwrap(),
    );
    assert!(f.critic_loss.is_finite() && w.critic_loss.is_finite());

    // Two more updates on wgpu: finite, and one read each (two with the actor's step).
    let mut reads = vec![first_reads];
    for step in 1..3 {
        let batch = wgpu.pixel_batch(&replay_batch, [SIZE, SIZE]);
        let before = device_reads();
        let stats = wgpu.update(&batch, 1000 + step).unwrap();
        reads.push(device_reads() - before);
        assert!(stats.critic_loss.is_finite(), "update {step}: {stats:?}");
    }
    assert_eq!(reads, [2, 1, 2], "reads from the device per update on wgpu");
    let logged = wgpu.take_logged_means();
    assert!(logged.alpha.is_some_and(f32::is_finite) && logged.beta.is_some());
}

#[cfg(not(feature = "wgpu"))]
#[test]
#[ignore = "needs the wgpu feature and a Vulkan driver (mesa-vulkan-drivers will do): \
            cargo test --release --workspace --features simoun-train/wgpu --test wgpu_update"]
fn a_flex_checkpoint_resumes_and_trains_on_wgpu() {}

/// A tiny pixel run stopped on flex with a checkpoint, resumed on wgpu (`--backend wgpu`),
/// stopped there again and resumed without the flag: each stage ends in a checkpoint, the
/// run reaches its budget on wgpu, and its evaluations are logged once each.
#[cfg(feature = "wgpu")]
#[test]
fn a_flex_checkpoint_resumes_and_trains_on_wgpu() {
    use simoun_train::checkpoint::{load_state, locate};
    use std::process::Command;

    let dir = std::env::temp_dir().join(format!("simoun-wgpu-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = |mut command: Command| {
        let out = command.env("RUST_BACKTRACE", "0").output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let d = dir.to_str().unwrap();
    let resume = |extra: &[&str]| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_simoun"));
        command.args(["train", "--resume", d]).args(extra);
        run(command)
    };
    // The tiny pixel run, updating from 20 transitions and checkpointing every 200 steps.
    let sets: Vec<&str> = common::TINY_PIXELS
        .iter()
        .copied()
        .chain(["init_transitions=20", "checkpoint_every=200"])
        .collect();
    let mut first = common::pixel_run(&dir, &sets);
    first.args(["--stop-at", "400"]);
    run(first);
    let state = |d: &std::path::Path| load_state(&locate(d).unwrap()).unwrap();
    assert_eq!(
        (state(&dir).env_step, state(&dir).config.backend),
        (400, "flex".into())
    );
    let said = resume(&["--backend", "wgpu", "--stop-at", "600"]);
    assert!(said.contains("resume: backend wgpu"), "{said}");
    let s = state(&dir);
    assert_eq!((s.env_step, s.config.backend.as_str()), (600, "wgpu"));
    resume(&[]);
    let s = state(&dir);
    assert_eq!((s.env_step, s.config.backend.as_str()), (800, "wgpu"));
    assert!(s.agent.updates > 0);
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let steps: Vec<&str> = eval
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(steps, ["0", "800"], "{eval}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(not(feature = "wgpu"))]
#[test]
#[ignore = "needs the wgpu feature and a Vulkan driver (mesa-vulkan-drivers will do): \
            cargo test --release --workspace --features simoun-train/wgpu --test wgpu_update"]
fn the_device_attention_matches_the_composition_on_wgpu() {}

/// On the Vulkan device, the structure attention's fused kernels (what the GPU path runs)
/// and its one-map op (their fallback) each equal burn's composition on the same inputs:
/// values and the gradients of queries, every key frame and values, at DMControl's 35x35
/// maps, at odd sizes and with fewer key positions than query positions, for both readings
/// of the outer softmax.
#[cfg(feature = "wgpu")]
#[test]
fn the_device_attention_matches_the_composition_on_wgpu() {
    use burn::tensor::{DType, Shape};
    use burn::tensor::{Device, DeviceKind, Distribution, Tensor};
    use simoun_kernels::structure_attention::fused::fused_serves_shapes;
    use simoun_kernels::structure_attention::{
        OuterNorm, SoftmaxAxis, structure_attention, structure_attention_composed,
        structure_attention_one_map,
    };
    // Which path serves follows from the shapes alone (burn's fusion queues the op before
    // it runs): one row beyond 16 KB of shared memory, or another element type, is the
    // one-map path's.
    let serves = |b, nk, d, n, m, c, dtype| {
        let shape = |dims: &[usize]| Shape::from(dims.to_vec());
        fused_serves_shapes(
            &shape(&[b, d, n]),
            &shape(&[b, nk, d, m]),
            &shape(&[b, c, m]),
            [dtype; 3],
        )
    };
    assert!(!serves(2, 2, 32, 1225, 4000, 32, DType::F32), "a 16 KB row");
    assert!(
        !serves(2, 2, 32, 4000, 1225, 32, DType::F32),
        "a 16 KB column"
    );
    assert!(!serves(2, 2, 32, 1225, 1225, 32, DType::F16), "f16");
    let device = Device::wgpu(DeviceKind::DefaultDevice).autodiff();
    device.seed(7);
    for (b, nk, d, n, m, c, outer) in [
        (2, 2, 32, 1225, 1225, 32, OuterNorm::Softmax),
        (2, 3, 3, 7, 7, 2, OuterNorm::Softmax),
        (3, 2, 5, 301, 37, 9, OuterNorm::Softmax),
        (2, 2, 32, 1225, 1225, 32, OuterNorm::Mean),
        (3, 1, 5, 37, 301, 9, OuterNorm::Mean),
    ] {
        // So that "fused" below is the kernels, not their fallback.
        assert!(serves(b, nk, d, n, m, c, DType::F32), "{n}x{m}");
        let normal = Distribution::Normal(0.0, 1.0);
        let q = Tensor::<3>::random([b, d, n], normal, &device);
        let keys = Tensor::<4>::random([b, nk, d, m], normal, &device);
        let v = Tensor::<3>::random([b, c, m], normal, &device);
        let r = Tensor::<3>::random([b, c, n], normal, &device);
        let run = |path: &str| {
            let (q, keys, v) = (
                q.clone().require_grad(),
                keys.clone().require_grad(),
                v.clone().require_grad(),
            );
            let (q2, k2, v2) = (q.clone(), keys.clone(), v.clone());
            let out = match path {
                // `structure_attention` dispatches to the fused kernels on a wgpu device.
                "fused" => structure_attention(q2, k2, v2, 0.5, outer, SoftmaxAxis::Keys),
                "one-map" => structure_attention_one_map(q2, k2, v2, 0.5, outer),
                _ => structure_attention_composed(q2, k2, v2, 0.5, outer, SoftmaxAxis::Keys),
            };
            let grads = (out.clone() * r.clone()).sum().backward();
            let host = |t: Tensor<3>| t.into_data().try_to_vec::<f32>().unwrap();
            [
                host(out),
                host(q.grad(&grads).unwrap()),
                host(keys.grad(&grads).unwrap().reshape([b, nk * d, m])),
                host(v.grad(&grads).unwrap()),
            ]
        };
        let reference = run("composed");
        for path in ["fused", "one-map"] {
            let ours = run(path);
            for (i, what) in ["output", "dq", "dkeys", "dv"].iter().enumerate() {
                let scale = reference[i].iter().fold(0.0f32, |a, x| a.max(x.abs()));
                assert!(scale > 1e-6, "{n}x{m} {outer:?} {what} is not trivial");
                let worst = ours[i]
                    .iter()
                    .zip(&reference[i])
                    .fold(0.0f32, |w, (a, e)| w.max((a - e).abs() / scale));
                // The same f32 ops in another order: relative to the largest value.
                assert!(
                    worst < 1e-4,
                    "{path} {n}x{m} {outer:?} {what}: {worst} of {scale}"
                );
            }
        }
    }
}
