//! The direct input gradient of a stride-1 convolution: the forward convolution of the
//! output gradient, zero-padded by `k - 1`, with the flipped and transposed kernel,
//! through the forward kernel.

use super::super::host;
use super::{ConvGeometry, Forward};
use std::mem::MaybeUninit;

/// The stride-1 convolution whose forward pass is `g`'s input gradient: output gradient
/// channels in, `g`'s input channels out, on the output gradient padded by `k - 1`.
pub(super) fn transposed(g: &ConvGeometry) -> ConvGeometry {
    ConvGeometry {
        batch: g.batch,
        c_in: g.c_out,
        h_in: g.h_in + g.kernel - 1,
        w_in: g.w_in + g.kernel - 1,
        c_out: g.c_in,
        kernel: g.kernel,
        stride: 1,
        padding: 0,
        direct: g.direct,
    }
}

/// The input gradient of a stride-1 convolution, prepared once per call.
pub(in crate::conv) struct InputGrad {
    transposed: ConvGeometry,
    forward: Forward,
    zero_bias: Vec<f32>,
}

impl InputGrad {
    /// Prepares the input gradient of `g` (which [`super::input_grad_applies`] accepted).
    pub(in crate::conv) fn new(g: &ConvGeometry, weight: &[f32]) -> Self {
        let t = transposed(g);
        let k = g.kernel;
        // w'[c][o][i][j] = w[o][c][k-1-i][k-1-j]
        let mut flipped = vec![0.0f32; weight.len()];
        for o in 0..g.c_out {
            for c in 0..g.c_in {
                for i in 0..k {
                    for j in 0..k {
                        flipped[((c * g.c_out + o) * k + i) * k + j] =
                            weight[((o * g.c_in + c) * k + (k - 1 - i)) * k + (k - 1 - j)];
                    }
                }
            }
        }
        Self {
            forward: Forward::new(&t, &flipped),
            zero_bias: vec![0.0; t.c_out],
            transposed: t,
        }
    }

    /// Scratch one image needs: the padded output gradient, then the forward's.
    pub(in crate::conv) fn scratch_len(&self) -> usize {
        let t = &self.transposed;
        t.c_in * t.h_in * t.w_in + self.forward.scratch_len(t)
    }

    /// One image's input gradient `[c_in, h_in, w_in]` (every element of `dx` written)
    /// from its output gradient `dy`, masked by the sign of the rectified output `y` when
    /// the ReLU was fused.
    pub(in crate::conv) fn image(
        &self,
        g: &ConvGeometry,
        dy: &[f32],
        y: Option<&[f32]>,
        dx: &mut [MaybeUninit<f32>],
        scratch: &mut [f32],
    ) {
        let t = &self.transposed;
        let (padded, rest) = scratch.split_at_mut(t.c_in * t.h_in * t.w_in);
        let (pad, h_out, w_out) = (g.kernel - 1, g.h_out(), g.w_out());
        for (o, plane) in padded.chunks_mut(t.h_in * t.w_in).enumerate() {
            plane[..pad * t.w_in].fill(0.0);
            plane[(pad + h_out) * t.w_in..].fill(0.0);
            for r in 0..h_out {
                let row = &mut plane[(r + pad) * t.w_in..][..t.w_in];
                row[..pad].fill(0.0);
                row[pad + w_out..].fill(0.0);
                let at = (o * h_out + r) * w_out;
                let (dst, src) = (&mut row[pad..pad + w_out], &dy[at..at + w_out]);
                match y {
                    Some(y) => {
                        for ((d, g), y) in dst.iter_mut().zip(src).zip(&y[at..at + w_out]) {
                            *d = host::relu_backward(*y, *g);
                        }
                    }
                    None => dst.copy_from_slice(src),
                }
            }
        }
        self.forward
            .image(t, padded, &self.zero_bias, false, dx, rest);
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{cases, close, naive, values};
    use super::super::{direct_kernels_available, shape_fits};
    use super::*;

    /// One image at a time into a fresh buffer.
    fn run(grad: &InputGrad, g: &ConvGeometry, dy: &[f32], y: Option<&[f32]>) -> Vec<f32> {
        let (image_in, image_out) = (g.c_in * g.h_in * g.w_in, g.c_out * g.h_out() * g.w_out());
        let mut scratch = vec![f32::NAN; grad.scratch_len()];
        let mut dx = vec![MaybeUninit::new(f32::NAN); g.batch * image_in];
        for (n, dx) in dx.chunks_mut(image_in).enumerate() {
            let o = n * image_out..(n + 1) * image_out;
            grad.image(g, &dy[o.clone()], y.map(|y| &y[o]), dx, &mut scratch);
        }
        // SAFETY: initialised above (and every element written again).
        dx.iter().map(|v| unsafe { v.assume_init() }).collect()
    }

    /// `<dx, e_n> = <dy, conv(e_n)>` for the linear map `x -> conv(x, w)` (no bias): the
    /// input gradient is its adjoint, checked column by column against the definition.
    #[test]
    fn input_grad_is_the_adjoint_of_the_convolution() {
        if !direct_kernels_available() {
            eprintln!("neither AVX-512 nor AVX2 on this CPU: the direct kernels do not run here");
            return;
        }
        for g in cases().into_iter().filter(|g| g.stride == 1) {
            let g = ConvGeometry { c_in: 8, ..g };
            assert!(shape_fits(&transposed(&g)), "{g:?}");
            let w = values(g.c_out * g.c_in * g.kernel * g.kernel, 4);
            let image_in = g.c_in * g.h_in * g.w_in;
            let dy = values(g.batch * g.c_out * g.h_out() * g.w_out(), 5);
            let grad = InputGrad::new(&g, &w);
            let dx = run(&grad, &g, &dy, None);
            let zeros = vec![0.0; g.c_out];
            for n in (0..g.batch * image_in).step_by(5) {
                let mut e = vec![0.0f32; g.batch * image_in];
                e[n] = 1.0;
                let want: f64 = naive(&g, &e, &w, &zeros)
                    .iter()
                    .zip(&dy)
                    .map(|(a, b)| f64::from(*a) * f64::from(*b))
                    .sum();
                assert!(
                    (f64::from(dx[n]) - want).abs() < 1e-4,
                    "{g:?} [{n}]: {} vs {want}",
                    dx[n]
                );
            }
            // Masked by a rectified output: the gradient of the masked dy.
            let y: Vec<f32> = values(dy.len(), 6).iter().map(|v| v.max(0.0)).collect();
            let masked: Vec<f32> = y
                .iter()
                .zip(&dy)
                .map(|(y, d)| if *y <= 0.0 { 0.0 } else { *d })
                .collect();
            let fused = run(&grad, &g, &dy, Some(&y));
            close(
                &fused,
                &run(&grad, &g, &masked, None),
                &format!("{g:?} fused"),
            );
        }
    }
}
